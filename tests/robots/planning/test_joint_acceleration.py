"""Acceleration limits (issue 13 item 2): what a user of the arms notices.

A command never changes a joint's speed by more than a_max·T_c (from rest, tracking, in a handover); a hold
from full speed brakes within the computed distance, on the stop the guard checked; the guard refuses a
command whose stop would leave the limits or enter an obstacle's margin, although the step itself is clear.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from config.schema import BoxObstacle, CellConfig, Pose, RobotConfig
from robots.collision.collision_scene import CollisionScene
from robots.geometry.se3 import translation
from robots.kinematics.arm_model import ArmModel
from robots.planning.cell_controller import CellController
from robots.planning.joint_acceleration import (
    accel_limited_step,
    braking_distance,
    braking_path,
    segment_commands,
    stopping_speed,
)
from robots.planning.joint_motion import joint_step
from robots.safety.command_guard import CommandGuard
from tests.robots.planning.two_arm_cell import OBJECT_X_M, OBJECT_Z_M, object_pose, two_arm_cell

T_C = 0.018
TOL = 1e-6  # [rad/s] on a speed change (the guard's own tolerance is 1e-6 rad per T_c)


def _limited(cell: CellConfig) -> CellConfig:
    """``cell`` with the acceleration limits on for every robot (the schema's default is off for now)."""
    return cell.model_copy(
        update={"robots": [r.model_copy(update={"acceleration_limits": True}) for r in cell.robots]}
    )


@pytest.fixture(scope="module")
def cell_and_arms():
    cell = _limited(two_arm_cell())
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    return cell, arms, CollisionScene(cell)


def _speed_changes(Q: np.ndarray) -> np.ndarray:
    """(n, 6) |Δv| per period of the commands ``Q`` (n + 1, 6) [rad], the first from rest."""
    V = np.diff(Q, axis=0) / T_C
    return np.abs(np.diff(np.vstack([np.zeros(6), V]), axis=0))


def test_the_default_accelerations_are_the_nominal_speeds_over_the_time_to_speed() -> None:
    cell = _limited(two_arm_cell())
    arm = ArmModel(cell.robots[0], cell.gripper)
    v_nominal = np.radians([287.0, 287.0, 319.0, 410.0, 320.0, 700.0])  # rx60.md, URDF
    np.testing.assert_allclose(arm.a_max, v_nominal / 0.2, rtol=1e-3)
    fixed = ArmModel(cell.robots[0].model_copy(update={"joint_accelerations": (10.0,) * 6}), cell.gripper)
    np.testing.assert_array_equal(fixed.a_max, np.full(6, 10.0))
    off = ArmModel(cell.robots[0].model_copy(update={"acceleration_limits": False}), cell.gripper)
    assert np.all(np.isinf(off.a_max))
    assert not RobotConfig(id="R9").acceleration_limits  # opt-in for now (README)
    with pytest.raises(ValidationError):
        RobotConfig(id="R9", joint_accelerations=(1.0, 1.0, 1.0, 1.0, 0.0, 1.0))


@settings(max_examples=200, deadline=None)
@given(v=st.lists(st.floats(-12.0, 12.0), min_size=6, max_size=6), a=st.floats(1.0, 80.0))
def test_the_stopping_speed_is_the_inverse_of_the_braking_law(v: list[float], a: float) -> None:
    """From speed v the synchronised stop covers d (this period's step included); stopping_speed(d) is v."""
    v_arr = np.asarray(v)
    a_arr = np.full(6, a)
    path = braking_path(np.zeros(6), v_arr, a_arr, T_C)
    Q = np.vstack([-v_arr * T_C, np.zeros(6), path, path[-1:] if path.shape[0] else np.zeros((1, 6))])
    assert np.all(_speed_changes(Q)[1:] <= a * T_C + TOL)  # every braking step within a_max (after the first)
    d, _ = braking_distance(v_arr, a_arr, T_C)
    k = int(np.argmax(np.abs(v_arr)))
    if abs(v_arr[k]) > 1e-9:
        vs = stopping_speed(np.array([d[k] + abs(v_arr[k]) * T_C]), np.array([a]), T_C)[0]
        assert vs == pytest.approx(abs(v_arr[k]), rel=1e-9, abs=1e-9)


def test_a_straight_segment_runs_from_rest_to_rest_within_the_limits(cell_and_arms) -> None:
    _, arms, _ = cell_and_arms
    arm = arms["R1"]
    rng = np.random.default_rng(3)
    for _ in range(50):
        q0 = rng.uniform(-1.0, 1.0, 6)
        q1 = q0 + rng.uniform(-1.5, 1.5, 6)
        C = segment_commands(q0, q1, arm.v_max, arm.a_max, T_C)
        Q = np.vstack([q0, C, C[-1:]])  # then at rest
        assert np.all(np.abs(np.diff(Q, axis=0)) <= arm.v_max * T_C + 1e-12)
        assert np.all(_speed_changes(Q) <= arm.a_max * T_C + TOL)
        np.testing.assert_array_equal(C[-1], q1)


def test_a_step_from_rest_never_changes_a_joint_speed_by_more_than_a_max_tc(cell_and_arms) -> None:
    """The operator's target jumps 5 cm: the arm accelerates, cruises and arrives at rest; every command's
    speed change is within a_max·T_c (before issue 13 the first command already moved at full speed)."""
    _, arms, _ = cell_and_arms
    c = CellController(*cell_and_arms)
    q = dict(c.initial_q)
    states = {"R1": "closed", "R2": "open"}
    T_target = translation(OBJECT_X_M, 0.05, OBJECT_Z_M)
    seen = {rid: [qq.copy()] for rid, qq in q.items()}
    last = q
    for k in range(1, 120):
        out = c.tick(k * T_C, last, states, T_target)
        for rid, qc in out.commands.items():
            seen[rid].append(qc.copy())
        last = dict(out.commands)
    for rid, Q in seen.items():
        Q = np.asarray(Q)
        assert np.all(_speed_changes(Q) <= arms[rid].a_max * T_C + TOL), rid
    Q1 = np.asarray(seen["R1"])
    first_speed = np.abs(Q1[1] - Q1[0]) / T_C
    assert np.all(first_speed <= arms["R1"].a_max * T_C + TOL)
    assert np.max(np.abs(Q1[-1] - Q1[-2])) < 1e-9  # arrived, at rest
    np.testing.assert_allclose(out.T_world_object[:3, 3], T_target[:3, 3], atol=1e-6)


def test_a_hold_from_full_speed_brakes_within_the_braking_distance_and_the_limits(cell_and_arms) -> None:
    """An idle arm swinging at full speed toward a far posture, then a latched hold: it decelerates along the
    stop the guard checked (its braking path), never stopping dead, never leaving the limits."""
    _, arms, _ = cell_and_arms
    arm = arms["R2"]
    c = CellController(*cell_and_arms)
    last = dict(c.initial_q)
    states = {"R1": "closed", "R2": "open"}
    goal = last["R2"].copy()
    goal[0] += 2.5  # J1, the slowest joint, 2.5 rad away: it reaches its full 5 rad/s
    c._idle_targets["R2"] = goal  # the idle posture the selection would give it
    Q = [last["R2"].copy()]
    for k in range(1, 22):  # 0.38 s: up to speed in 0.2 s, decelerating for the goal from 0.5 s
        out = c.tick(k * T_C, last, states, object_pose())
        Q.append(out.commands["R2"].copy())
        last = dict(out.commands)
    v = (Q[-1] - Q[-2]) / T_C
    assert abs(v[0]) == pytest.approx(arm.v_max[0], rel=1e-6)  # full speed
    expected = braking_path(Q[-1], v, arm.a_max, T_C)
    distance, time_s = braking_distance(v, arm.a_max, T_C)
    assert time_s == pytest.approx(0.2, abs=T_C)  # nominal speed over a_max: 0.2 s
    stop = []
    while c.moving:
        out = c.brake(states)
        stop.append(out.commands["R2"].copy())
    stop_arr = np.asarray(stop)
    np.testing.assert_allclose(stop_arr[: len(expected)], expected, atol=1e-12)
    Q_all = np.vstack([np.asarray(Q), stop_arr])
    assert np.all(_speed_changes(Q_all) <= arm.a_max * T_C + TOL)
    assert np.all((Q_all >= arm.q_lower) & (Q_all <= arm.q_upper))
    np.testing.assert_allclose(np.abs(stop_arr[-1] - Q[-1]), distance, atol=1e-12)
    assert 0.4 < distance[0] < 0.5  # J1 from 5.0 rad/s at 25 rad/s²: v²/2a = 0.50 rad, 0.45 in 18 ms steps


def _guard_with_box(box_position: tuple[float, float, float]) -> tuple[CommandGuard, ArmModel, CollisionScene]:
    cell = _limited(two_arm_cell())
    box = BoxObstacle(name="wall", pose=Pose(position=box_position), size=(0.4, 0.05, 0.8))
    cell = cell.model_copy(update={"obstacles": [box]})
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    scene = CollisionScene(cell)
    return CommandGuard.for_cell(cell, arms, scene, comm_period_s=T_C), arms["R1"], scene


def test_the_guard_refuses_a_command_whose_braking_path_enters_an_obstacle() -> None:
    """R1 swings J1 toward a wall at full speed: the command's own step is clear, its stop at a_max is not.
    The same command from a slow swing (a short stop) is accepted."""
    guard, arm, scene = _guard_with_box((-0.3, 0.5, 0.4))  # in the swing of R1's gripper about J1
    q0 = np.array([0.0, 0.3, 1.2, 0.0, 1.2, 0.0])
    moving = [i for i, cap in enumerate(arm.capsules) if cap.name != "base_link"]

    def clearance(q: np.ndarray) -> float:
        seg = arm.capsule_segments(q[None])[:, moving]
        return float(
            scene.link_distances(seg, arm.capsule_radii[moving], include_line_of_sight=False).min_distance[0]
        )

    # where the swing reaches the margin
    thetas = np.linspace(0.0, 2.0, 2001)
    hit = next(t for t in thetas if clearance(q0 + t * np.eye(6)[0]) < guard.safety_distance)
    v = np.zeros(6)
    v[0] = arm.v_max[0]
    distance, _ = braking_distance(v, arm.a_max, T_C)
    q_new = q0 + (hit - 0.5 * distance[0]) * np.eye(6)[0]  # half its stop before the margin
    q_last = q_new - v * T_C
    assert clearance(q_new) > guard.safety_distance
    assert clearance(q_last) > guard.safety_distance
    verdict = guard.check("R1", q_last, q_new, q_others={}, T_world_object=None, holder_ids=set(), v_last=v)
    assert not verdict.accepted
    assert "braking path" in (verdict.reason or "")
    assert "wall" in (verdict.reason or "")
    # refused: the arm takes the next step of the stop checked for q_last (it does not stop dead)
    assert 0.0 < verdict.q_command[0] - q_last[0] < v[0] * T_C
    slow = np.zeros(6)
    slow[0] = 0.5
    verdict = guard.check(
        "R1", q_new - slow * T_C, q_new, q_others={}, T_world_object=None, holder_ids=set(), v_last=slow
    )
    assert verdict.accepted, verdict.reason


def test_the_guard_refuses_a_command_whose_braking_path_leaves_the_joint_limits() -> None:
    guard, arm, _ = _guard_with_box((3.0, 3.0, 0.4))  # the wall far away
    v = np.zeros(6)
    v[3] = arm.v_max[3]  # J4 at full speed toward its upper limit
    distance, _ = braking_distance(v, arm.a_max, T_C)
    q_new = np.array([0.0, 0.3, 1.2, 0.0, 1.2, 0.0])
    q_new[3] = arm.q_upper[3] - 0.5 * distance[3]
    verdict = guard.check(
        "R1", q_new - v * T_C, q_new, q_others={}, T_world_object=None, holder_ids=set(), v_last=v
    )
    assert not verdict.accepted
    assert "braking path: J4" in (verdict.reason or "")
    q_new[3] = arm.q_upper[3] - 1.01 * distance[3]
    verdict = guard.check(
        "R1", q_new - v * T_C, q_new, q_others={}, T_world_object=None, holder_ids=set(), v_last=v
    )
    assert verdict.accepted, verdict.reason


def test_the_guard_refuses_a_speed_jump_from_rest(cell_and_arms) -> None:
    _, arms, scene = cell_and_arms
    guard = CommandGuard.for_cell(cell_and_arms[0], arms, scene, comm_period_s=T_C)
    arm = arms["R1"]
    q = np.array([0.0, 0.3, 1.2, 0.0, 1.2, 0.0])
    jump = joint_step(q, q + 1.0, arm.v_max, T_C)  # full speed in one period
    verdict = guard.check("R1", q, jump, q_others={}, T_world_object=None, holder_ids=set())
    assert not verdict.accepted
    assert "acceleration limit" in (verdict.reason or "")
    np.testing.assert_array_equal(verdict.q_command, q)  # at rest: it stays
    ramp = accel_limited_step(q, np.zeros(6), jump, q + 1.0, arm.v_max, arm.a_max, T_C)
    assert guard.check("R1", q, ramp, q_others={}, T_world_object=None, holder_ids=set()).accepted


@pytest.mark.parametrize("latched", [False, True])
def test_two_arms_holding_the_object_brake_together_without_parting(cell_and_arms, latched: bool) -> None:
    """Both grippers on the cube, the operator carrying it at 5 cm/s, then a hold (the controller's, or a
    latched one of the service: ``brake``): the object's motion is limited once for both arms, so both put it
    at the same pose on every tick of the stop too."""
    from robots.geometry.se3 import pose_inverse
    from tests.robots.planning.test_cell_controller import FakeGripper, _selection

    cell, _, scene = cell_and_arms
    planning = cell.method.planning.model_copy(update={"both_hold_s": 2.0})
    # slow drives (3 rad/s², 2 s to a 0.5 m/s slide), so that 5 cm/s takes several periods to stop
    slow = {"joint_accelerations": (3.0,) * 6, "time_to_speed_s": 2.0}
    cell = cell.model_copy(
        update={
            "method": cell.method.model_copy(update={"planning": planning}),
            "robots": [r.model_copy(update=slow) for r in cell.robots],
        }
    )
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    c = CellController(cell, arms, scene)
    grippers = {"R1": FakeGripper(True), "R2": FakeGripper(False)}
    last = dict(c.initial_q)
    c.tick(0.0, last, {k: g.state for k, g in grippers.items()}, object_pose())
    c.on_selection(_selection(0.0, "R2", 4))
    v_last = {rid: np.zeros(6) for rid in last}
    both, braking = 0, 0
    t_hold = None
    t_carry: float | None = None  # the operator starts carrying once both hold
    for k in range(1, 1500):
        t = k * T_C
        T_target = translation(OBJECT_X_M, 0.0 if t_carry is None else 0.05 * (t - t_carry), OBJECT_Z_M)
        states = {rid: g.state for rid, g in grippers.items()}
        out = c.brake(states) if latched and t_hold is not None else c.tick(t, last, states, T_target)
        for rid, g in grippers.items():
            g.update(out.gripper[rid])
        for rid, qc in out.commands.items():
            v = (qc - last[rid]) / T_C
            assert np.all(np.abs(v - v_last[rid]) <= arms[rid].a_max * T_C + 1e-4), (rid, k)
            v_last[rid] = v
        last = dict(out.commands)
        if out.holders == frozenset({"R1", "R2"}) and grippers["R2"].state == "closed":
            t_carry = t if t_carry is None else t_carry
            both += 1
            T1 = arms["R1"].object_pose(last["R1"], pose_inverse(c.T_object_tool[1]))
            T2 = arms["R2"].object_pose(last["R2"], pose_inverse(c.T_object_tool[4]))
            assert np.max(np.abs(np.asarray(T1) - np.asarray(T2))) < 1e-6, k  # no squeeze, no parting
            if both == 10:
                assert np.max(np.abs(v_last["R2"])) > 0.01  # both moving with the object
                c.hold("test")
                t_hold = t
            elif t_hold is not None:
                braking += int(c.moving)
        if t_hold is not None and not c.moving:
            break
    assert t_hold is not None, "both arms never held the object"
    assert braking >= 1  # it braked over more than one period (not a dead stop)
    assert not c.moving
