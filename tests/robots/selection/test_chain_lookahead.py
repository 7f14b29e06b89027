"""The chain look-ahead (robots.selection.chain_lookahead): the oracle's tests over the operator's extrapolated
motion decide when to hand over, to which arm, grasp and branch, and how fast the operator may go."""

from __future__ import annotations

import math

import numpy as np
import pytest

from config.loader import load_cell
from robots.feasibility.arm_windows import ArmWindowSampler, Blocked
from robots.feasibility.task_path import RotationTask
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps
from robots.selection.chain_lookahead import ArmState, ChainLookahead, travel_time_s

CELL = load_cell("inspection")
ARMS = {r.id: ArmModel(r, CELL.gripper) for r in CELL.robots}
STEP_S = 0.25
RATE = 0.25  # rad/s, the task table's turns


def _turn(start_deg: float, axis=(0.0, 0.0, 1.0), horizon_s: float = 20.0) -> np.ndarray:
    """The object's poses every STEP_S along a turn at RATE from ``start_deg``, sample 0 now."""
    T0 = np.eye(4)
    T0[:3, 3] = CELL.object.initial_pose.position
    task = RotationTask("turn", T0, np.asarray(axis), math.radians(start_deg) + RATE * horizon_s + 1e-6)
    return task.poses(math.radians(start_deg) + RATE * STEP_S * np.arange(int(horizon_s / STEP_S) + 1))


def _holding(robot_id: str, grasp: int, T_world_object: np.ndarray) -> np.ndarray:
    """A configuration of ``robot_id`` holding the object with ``grasp`` there (the first branch that can)."""
    s = ArmWindowSampler(CELL, ARMS, object_grasps(CELL.object)).sample(robot_id, grasp, T_world_object[None])
    b = int(np.flatnonzero(s.hold[0] == Blocked.OK)[0])
    return s.q[0, b]


@pytest.fixture(scope="module")
def lookahead() -> ChainLookahead:
    return ChainLookahead(CELL, ARMS, margin_s=CELL.method.selection.lookahead_margin_s)


def _others(q: np.ndarray, busy_face_grasps: tuple[int, ...]) -> list[ArmState]:
    return [ArmState("R2", q, tuple(g for g in range(8) if g not in busy_face_grasps))]


def test_a_turn_the_pair_can_do_is_planned_over_the_whole_horizon(lookahead: ChainLookahead) -> None:
    poses = _turn(0.0)
    q1 = _holding("R1", 3, poses[0])  # R1 on its −y face, as the cell starts
    q2 = np.asarray(CELL.robots[1].home_q, dtype=np.float64)
    plan = lookahead.plan(
        poses, STEP_S, ArmState("R1", q1, tuple([3, *[g for g in range(8) if g != 3]])), _others(q2, (3,)),
        previous_scale=1.0, min_scale=0.2, fine_samples=33,
    )  # fmt: skip
    # R1 alone meets trouble within the horizon (its window about z is ~100°, 20 s is 286°); the chain carries
    # the object far beyond it
    assert math.isfinite(plan.hold_s)
    assert plan.reach_s > plan.hold_s + 5.0
    assert plan.speed_scale == 1.0  # no need to slow the operator down
    # a handover Eq. 13 may start now goes to R2 on a free face, on a branch R2 can reach
    for option in [*plan.allowed.values(), *([plan.handover] if plan.handover else [])]:
        assert option.robot_id == "R2"
        assert option.grasp != 3
        assert np.all(option.q_branch >= ARMS["R2"].q_lower)
        assert np.all(option.q_branch <= ARMS["R2"].q_upper)


def test_the_handover_starts_when_waiting_would_lose_the_chain(lookahead: ChainLookahead) -> None:
    """Just before R1's window about z closes, the plan hands over now rather than let Eq. 13 wait."""
    q2 = np.asarray(CELL.robots[1].home_q, dtype=np.float64)
    started = None
    for start_deg in np.arange(0.0, 120.0, 5.0):
        poses = _turn(float(start_deg))
        sampler = ArmWindowSampler(CELL, ARMS, object_grasps(CELL.object))
        s = sampler.sample("R1", 3, poses[:1])
        if not np.any(s.hold[0] == Blocked.OK):
            break
        q1 = _holding("R1", 3, poses[0])
        plan = lookahead.plan(
            poses, STEP_S, ArmState("R1", q1, (3,)), _others(q2, (3,)), previous_scale=1.0, min_scale=0.2,
            fine_samples=33,
        )  # fmt: skip
        if plan.handover is not None:
            started = (float(start_deg), plan)
            break
    assert started is not None, "the plan never handed over while R1's window closed"
    _deg, plan = started
    assert plan.handover is not None
    # it starts before R1's own window is over, with time for the handover (≈ 0.8 s) and the margin
    assert plan.hold_s > 0.5
    assert plan.handover.reach_s > plan.hold_s


def test_a_dead_end_is_not_slowed_down_for(lookahead: ChainLookahead) -> None:
    """No other arm at all: slowing the operator would only delay a hold nothing can prevent."""
    poses = _turn(10.0)
    q1 = _holding("R1", 3, poses[0])
    plan = lookahead.plan(poses, STEP_S, ArmState("R1", q1, (3,)), [], previous_scale=1.0, min_scale=0.2)
    assert plan.handover is None
    assert not plan.allowed
    assert plan.reach_s == plan.hold_s < math.inf
    assert plan.speed_scale == 1.0


def test_travel_time_is_the_slowest_joint_at_its_speed_limit_plus_the_overhead() -> None:
    v = ARMS["R1"].v_max
    q0 = np.zeros(6)
    q1 = np.zeros((1, 6))
    q1[0, 5] = v[5] * 0.5  # half a second on J6
    assert travel_time_s(q0, q1, v)[0] == pytest.approx(0.5 + 0.15)


def test_no_handover_starts_for_a_meeting_predicted_far_ahead(monkeypatch: pytest.MonkeyPatch) -> None:
    """An R2 that needs seconds to reach its pre-grasp (here: at 7 % of its speed): the plan would start a
    handover meeting the object 5 s ahead on the extrapolated turn; it does not commit to a meeting beyond
    MEET_COMMIT_S (a guess about the operator: a transfer under way is not re-planned), a later plan does."""
    from robots.kinematics.arm_model import ArmModel
    from robots.selection import chain_lookahead

    cell = CELL.model_copy(deep=True)
    cell.robots[1].speed_scale = 0.07
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    slow = ChainLookahead(cell, arms, margin_s=cell.method.selection.lookahead_margin_s)
    poses = _turn(0.0)
    q1 = _holding("R1", 3, poses[0])
    q2 = np.asarray(cell.robots[1].home_q, dtype=np.float64)

    def plan() -> chain_lookahead.ChainPlan:
        return slow.plan(
            poses, STEP_S, ArmState("R1", q1, (3,)), _others(q2, (3,)), previous_scale=1.0, min_scale=0.2,
            fine_samples=33,
        )  # fmt: skip

    bound_s = chain_lookahead.MEET_COMMIT_S
    committed = plan()
    assert committed.handover is None
    assert not committed.allowed
    monkeypatch.setattr(chain_lookahead, "MEET_COMMIT_S", math.inf)
    unbounded = plan()  # what it found: a meeting farther out than the bound
    assert unbounded.handover is not None
    assert unbounded.handover.meet_in_s > bound_s


def test_a_plan_whose_time_is_up_stops_between_its_steps(lookahead: ChainLookahead) -> None:
    """The worker's deadline (a loaded host): the plan asks between its steps and stops at the first True,
    instead of running on while the next cycle's request waits."""
    from robots.selection.chain_lookahead import PlanCutShortError

    poses = _turn(0.0)
    q1 = _holding("R1", 3, poses[0])
    q2 = np.asarray(CELL.robots[1].home_q, dtype=np.float64)
    asked = []

    def time_up() -> bool:
        asked.append(True)
        return len(asked) >= 3

    with pytest.raises(PlanCutShortError):
        lookahead.plan(
            poses, STEP_S, ArmState("R1", q1, (3,)), _others(q2, (3,)), previous_scale=1.0, min_scale=0.2,
            fine_samples=33, should_stop=time_up,
        )  # fmt: skip
    assert len(asked) == 3
    whole = lookahead.plan(
        poses, STEP_S, ArmState("R1", q1, (3,)), _others(q2, (3,)), previous_scale=1.0, min_scale=0.2,
        fine_samples=33, should_stop=lambda: False,
    )  # fmt: skip
    assert whole.reach_s > 0.0
