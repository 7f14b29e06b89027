"""The cell controller on a two-arm cell: a full handover, tracking, holding, idle clearance."""

from __future__ import annotations

import numpy as np
import pytest

from robots.collision.collision_scene import CollisionScene
from robots.geometry.se3 import translation
from robots.kinematics.arm_model import ArmModel
from robots.planning.cell_controller import CellController, ControllerError
from robots.planning.handover import HandoverPhase
from robots.safety.command_guard import GuardVerdict
from robots.selection.selection_result import PredictedTrajectory, RobotEvaluation, SelectionResult
from tests.robots.planning.two_arm_cell import OBJECT_X_M, OBJECT_Z_M, object_pose, two_arm_cell

T_C = 0.018


class FakeGripper:
    """Reports CLOSED/OPEN ``n`` ticks after the command changed (CLOSING/OPENING before)."""

    def __init__(self, closed: bool, n: int = 5) -> None:
        self.commanded = closed
        self.n = n
        self.ticks_since = n

    def update(self, commanded: bool) -> None:
        if commanded != self.commanded:
            self.commanded = commanded
            self.ticks_since = 0
        else:
            self.ticks_since += 1

    @property
    def state(self) -> str:
        if self.ticks_since < self.n:
            return "closing" if self.commanded else "opening"
        return "closed" if self.commanded else "open"


def _evaluation(rid: str, grasp: int | None, available: bool = True) -> RobotEvaluation:
    return RobotEvaluation(
        robot_id=rid, grasp=grasp, q_grasp=None, RJ=1.0, J_bar=np.ones(6), Phi=1.0, CR=1.0, t_imp_s=5.0,
        t_transf_s=0.5, availability=0.9, Reval=1.0 if available else 0.0, dReval_dt=0.0, Q=1.0,
        available=available, reason=None if available else "unreachable",
    )  # fmt: skip


def _selection(t: float, selected: str | None, r2_grasp: int | None, hold_reason: str | None = None):
    pred = PredictedTrajectory(
        times_s=np.array([t]), positions=np.zeros((1, 3)), orientations_wxyz=np.array([[1.0, 0, 0, 0]]),
        std=np.zeros((1, 6)), acceleration=0.0, window=4,
    )  # fmt: skip
    return SelectionResult(
        time_s=t, selected=selected, hold_reason=hold_reason, prediction=pred,
        robots={"R1": _evaluation("R1", 1), "R2": _evaluation("R2", r2_grasp)},
    )  # fmt: skip


@pytest.fixture(scope="module")
def cell_and_arms():
    cell = two_arm_cell()
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    return cell, arms, CollisionScene(cell)


def _controller(cell_and_arms) -> CellController:
    cell, arms, scene = cell_and_arms
    return CellController(cell, arms, scene)


def test_initial_state_holds_the_object_at_its_initial_pose(cell_and_arms) -> None:
    c = _controller(cell_and_arms)
    assert c.active_id == "R1"
    np.testing.assert_allclose(c.T_world_object[:3, 3], (OBJECT_X_M, 0.0, OBJECT_Z_M), atol=1e-9)


@pytest.mark.parametrize("acceleration_limits", [False, True])
def test_full_handover_never_drops_the_object(cell_and_arms, acceleration_limits: bool) -> None:
    cell, arms, scene = cell_and_arms
    if acceleration_limits:
        cell = cell.model_copy(
            update={"robots": [r.model_copy(update={"acceleration_limits": True}) for r in cell.robots]}
        )
        arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
        assert np.all(np.isfinite(arms["R1"].a_max))
    c = CellController(cell, arms, scene)
    grippers = {"R1": FakeGripper(True), "R2": FakeGripper(False)}
    q = dict(c.initial_q)
    T_target = object_pose()
    out = c.tick(0.0, q, {k: g.state for k, g in grippers.items()}, T_target)
    c.on_selection(_selection(0.0, "R2", 4))  # R2 takes the +z face
    assert c.transfer_running
    phases = []
    both_hold_target_errors = []
    last = dict(out.commands)
    v_last = {rid: np.zeros(6) for rid in last}
    for k in range(1, 1500):
        t = k * T_C
        # the operator drifts the cube slowly along +y (5 mm/s)
        T_target = translation(OBJECT_X_M, 0.005 * t, OBJECT_Z_M)
        out = c.tick(t, last, {rid: g.state for rid, g in grippers.items()}, T_target)
        for rid, g in grippers.items():
            g.update(out.gripper[rid])
        assert len(out.holders) >= 1
        # a gripper opens only once the other one reports closed
        if not out.gripper["R1"] and out.transfer.phase is not HandoverPhase.NONE:
            assert grippers["R2"].state == "closed" or not out.gripper["R2"]
        for rid, qc in out.commands.items():
            assert np.all(qc >= arms[rid].q_lower)
            assert np.all(qc <= arms[rid].q_upper)
            assert np.all(np.abs(qc - last[rid]) <= arms[rid].v_max * T_C + 1e-6)
            # acceleration limits in every phase (the approach's joint leg, the slides, both holding)
            v = (qc - last[rid]) / T_C
            assert np.all(np.abs(v - v_last[rid]) <= arms[rid].a_max * T_C + 1e-4), (rid, k, out.transfer.phase)
            v_last[rid] = v
        if out.holders == frozenset({"R1", "R2"}) and out.hold_reason is None:
            both_hold_target_errors.append(np.linalg.norm(out.T_world_object[:3, 3] - T_target[:3, 3]))
        if not phases or phases[-1] != out.transfer.phase:
            phases.append(out.transfer.phase)
        last = dict(out.commands)
        if out.transfer.phase is HandoverPhase.NONE and k > 5:
            break
    assert phases == [
        HandoverPhase.APPROACH, HandoverPhase.GRASP, HandoverPhase.RELEASE, HandoverPhase.RETREAT,
        HandoverPhase.NONE,
    ], phases  # fmt: skip
    assert c.active_id == "R2"
    assert out.gripper == {"R1": False, "R2": True}
    assert both_hold_target_errors, "both arms never held the object while following the operator"
    assert max(both_hold_target_errors) < 1e-3


def test_unreachable_target_holds_with_reason(cell_and_arms) -> None:
    c = _controller(cell_and_arms)
    q = dict(c.initial_q)
    states = {"R1": "closed", "R2": "open"}
    out = c.tick(0.0, q, states, object_pose())
    T_before = out.T_world_object.copy()
    out = c.tick(T_C, out.commands, states, translation(3.0, 0.0, OBJECT_Z_M))
    assert out.held
    assert "unreachable" in (out.hold_reason or "")
    np.testing.assert_array_equal(out.T_world_object, T_before)


def test_bad_target_is_an_error_and_changes_nothing(cell_and_arms) -> None:
    c = _controller(cell_and_arms)
    q = dict(c.initial_q)
    T = object_pose()
    T[0, 3] = np.nan
    with pytest.raises(ControllerError):
        c.tick(0.0, q, {"R1": "closed", "R2": "open"}, T)
    np.testing.assert_allclose(c.T_world_object[:3, 3], (OBJECT_X_M, 0.0, OBJECT_Z_M), atol=1e-9)


def _run(c: CellController, grippers: dict[str, FakeGripper], last, n: int, t0: float, T_target):
    outs = []
    for k in range(n):
        t = t0 + k * T_C
        out = c.tick(t, last, {rid: g.state for rid, g in grippers.items()}, T_target)
        for rid, g in grippers.items():
            g.update(out.gripper[rid])
        assert len(out.holders) >= 1
        last = dict(out.commands)
        outs.append(out)
    return outs, last


def test_incoming_arm_unavailable_during_approach_aborts_and_keeps_the_holder(cell_and_arms) -> None:
    c = _controller(cell_and_arms)
    grippers = {"R1": FakeGripper(True), "R2": FakeGripper(False)}
    T_target = object_pose()
    c.on_selection(_selection(0.0, "R2", 4))
    last = dict(c.initial_q)
    n = 0
    while c._handover is not None and not c._handover.cartesian:  # until it is on its straight leg
        outs, last = _run(c, grippers, last, 1, n * T_C, T_target)
        n += 1
        assert n < 400, "the approach's joint leg did not end"
    assert outs[-1].transfer.phase is HandoverPhase.APPROACH
    unavailable = _selection(n * T_C, "R1", 4)
    unavailable.robots["R2"] = _evaluation("R2", 4, available=False)
    c.on_selection(unavailable)
    outs, last = _run(c, grippers, last, 200, (n + 1) * T_C, T_target)
    assert outs[-1].transfer.phase is HandoverPhase.NONE
    assert c.active_id == "R1"
    assert all(o.gripper["R1"] for o in outs)
    assert not c.transfer_running


def test_stuck_incoming_gripper_aborts_without_dropping(cell_and_arms) -> None:
    c = _controller(cell_and_arms)
    grippers = {"R1": FakeGripper(True), "R2": FakeGripper(False, n=10**6)}  # R2 never reports closed
    T_target = object_pose()
    c.on_selection(_selection(0.0, "R2", 4))
    outs, _ = _run(c, grippers, dict(c.initial_q), 600, 0.0, T_target)
    phases = [o.transfer.phase for o in outs]
    assert HandoverPhase.GRASP in phases
    assert all(o.gripper["R1"] for o in outs), "R1 opened although R2 never reported closed"
    assert all(o.holders == frozenset({"R1"}) for o in outs)


def test_idle_arm_keeps_clear_of_the_active_arm_and_the_line_of_sight() -> None:
    cell = two_arm_cell(camera=True)
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    scene = CollisionScene(cell)
    c = CellController(cell, arms, scene)
    grippers = {"R1": FakeGripper(True), "R2": FakeGripper(False)}
    T_target = object_pose()
    c.on_selection(_selection(0.0, "R1", 4))  # R1 keeps the task; R2's best grasp is the +z face
    outs, last = _run(c, grippers, dict(c.initial_q), 150, 0.0, T_target)
    assert not c.transfer_running
    from robots.collision.segment_distance import capsule_pair_distances

    for o in outs:
        seg1 = arms["R1"].capsule_segments(o.commands["R1"][None])[0]
        seg2 = arms["R2"].capsule_segments(o.commands["R2"][None])[0]
        d_arms = capsule_pair_distances(seg2, arms["R2"].capsule_radii, seg1, arms["R1"].capsule_radii).min()
        assert d_arms >= cell.method.collision.safety_distance
        d_scene = scene.link_distances(
            seg2[None], arms["R2"].capsule_radii, T_world_object=o.T_world_object
        ).distance.min()
        assert d_scene >= cell.method.collision.safety_distance
    # it got there: near the +y face, backed off beyond the pre-grasp standoff
    p_tool = arms["R2"].tool_pose(last["R2"])[:3, 3]
    dist = np.linalg.norm(p_tool - outs[-1].T_world_object[:3, 3])
    assert cell.object.pregrasp_standoff < dist < 4 * cell.object.pregrasp_standoff
    assert p_tool[2] > outs[-1].T_world_object[2, 3] + 0.05  # above the cube, by its +z face


class _WallBehind:
    """The real guard, plus a wall the test raises behind ``robot_id``: once ``up``, every command that moves
    that arm is refused (as a wrist next to an obstacle would be)."""

    def __init__(self, guard, robot_id: str) -> None:
        self._guard = guard
        self.robot_id = robot_id
        self.up = False
        self.refused = 0

    def check(self, robot_id, q_last_command, q_new, **kw):
        if self.up and robot_id == self.robot_id and np.any(np.asarray(q_new) != np.asarray(q_last_command)):
            self.refused += 1
            return GuardVerdict(False, np.asarray(q_last_command, dtype=np.float64).copy(), "wall behind R1")
        return self._guard.check(robot_id, q_last_command, q_new, **kw)

    def __getattr__(self, name):
        return getattr(self._guard, name)


def test_a_blocked_retreat_ends_the_transfer_and_the_released_arm_goes_idle(cell_and_arms) -> None:
    """R1 has released the cube to R2 and cannot back off along its normal: after the stall timeout the
    transfer ends anyway (R2 active and holding, R1 open and no longer part of a transfer) instead of holding
    the object still for ever."""
    c = _controller(cell_and_arms)
    wall = _WallBehind(c.guard, "R1")
    c.guard = wall
    grippers = {"R1": FakeGripper(True), "R2": FakeGripper(False)}
    T_target = object_pose()
    c.on_selection(_selection(0.0, "R2", 4))
    last = dict(c.initial_q)
    t = 0.0
    for _ in range(1500):
        out = c.tick(t, last, {rid: g.state for rid, g in grippers.items()}, T_target)
        for rid, g in grippers.items():
            g.update(out.gripper[rid])
        last = dict(out.commands)
        t += T_C
        if out.transfer.phase is HandoverPhase.RETREAT:
            break
    assert out.transfer.phase is HandoverPhase.RETREAT
    wall.up = True
    outs, last = _run(c, grippers, last, int(3.0 / T_C), t, T_target)
    assert wall.refused > 0
    ended = next(i for i, o in enumerate(outs) if o.transfer.phase is HandoverPhase.NONE)
    stall = c.planning.stall_timeout_s
    assert stall - 2 * T_C <= ended * T_C <= stall + 3 * T_C, (ended * T_C, stall)
    assert all(o.transfer.phase is HandoverPhase.RETREAT for o in outs[:ended])
    assert all(o.holders == frozenset({"R2"}) for o in outs)
    assert c.active_id == "R2"
    assert outs[-1].gripper == {"R1": False, "R2": True}
    assert not outs[-1].held, outs[-1].hold_reason


def test_a_result_computed_for_the_previous_holder_does_not_hand_the_object_back(cell_and_arms) -> None:
    """R1 → R2 finished while the worker was evaluating with R1 active: that result's "selected R1" keeps
    the old holder in its own frame, and taken now it would start R2 → R1 at once. It is ignored; a result
    computed with R2 active is not."""
    c = _controller(cell_and_arms)
    grippers = {"R1": FakeGripper(True), "R2": FakeGripper(False)}
    T_target = object_pose()
    c.on_selection(_selection(0.0, "R2", 4), computed_for_active="R1")
    assert c.transfer_running
    last = dict(c.initial_q)
    t = 0.0
    while c.transfer_running:
        _, last = _run(c, grippers, last, 1, t, T_target)
        t += T_C
        assert t < 30.0
    assert c.active_id == "R2"
    c.on_selection(_selection(t, "R1", None), computed_for_active="R1")  # stale
    assert not c.transfer_running
    fresh = _selection(t, "R1", None)
    fresh.robots["R1"] = _evaluation("R1", 1)
    c.on_selection(fresh, computed_for_active="R2")
    assert c.transfer_running


def test_a_slightly_non_rigid_target_is_refused_up_front_not_inside_the_tick(cell_and_arms) -> None:
    """A rotation off by 1e-7 used to pass the controller's 1e-6 check and then raise in the IK (1e-9) in
    the middle of the tick: the service latched "internal error in the command loop"."""
    c = _controller(cell_and_arms)
    q = dict(c.initial_q)
    states = {"R1": "closed", "R2": "open"}
    out = c.tick(0.0, q, states, object_pose())
    for bad in ("rotation", "last_row"):
        T = object_pose()
        if bad == "rotation":
            T[0, 0] += 1e-7
        else:
            T[3, 0] = 1e-7
        with pytest.raises(ControllerError, match="rigid"):
            c.tick(T_C, out.commands, states, T)
    again = c.tick(T_C, out.commands, states, object_pose())
    np.testing.assert_array_equal(again.T_world_object, out.T_world_object)
