"""The operator's target: jumps, unreachable poses, speed caps, twist integration and the deadman."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from config.schema import ServerConfig, TimingConfig
from robots.geometry.se3 import pose_matrix, quat_angle_between
from server.teleop.messages import ErrorCode, ProtocolError
from server.teleop.operator_target import OperatorTarget

START = pose_matrix([0.5, 0.0, 0.5], [1.0, 0.0, 0.0, 0.0])


def inside_ball(T: np.ndarray) -> bool:
    """Reachable: within 0.3 m of (0.5, 0, 0.5) (a stand-in workspace for the reach check's contract)."""
    return bool(np.linalg.norm(T[:3, 3] - [0.5, 0.0, 0.5]) <= 0.3)


def make_target(**server: float) -> OperatorTarget:
    return OperatorTarget(ServerConfig(**server), TimingConfig(), T_world_target=START, reachable=inside_ball)


def test_pose_jump_and_unreachable_are_refused_and_change_nothing() -> None:
    t = make_target(max_step_m=0.05)
    with pytest.raises(ProtocolError) as info:
        t.set_pose([0.6, 0.0, 0.5], [1, 0, 0, 0], now_s=0.0)
    assert info.value.code is ErrorCode.JUMP
    with pytest.raises(ProtocolError) as info:
        t.set_pose([0.5, 0, 0.5], [0, 1, 0, 0], now_s=0.0)
    assert info.value.code is ErrorCode.JUMP
    np.testing.assert_array_equal(t.T_world_target, START)
    assert t.version == 0
    t.set_pose([0.54, 0.0, 0.5], [1, 0, 0, 0], now_s=0.0)
    assert t.version == 1
    far = make_target(max_step_m=1.0)
    with pytest.raises(ProtocolError) as info:
        far.set_pose([0.5, 0.0, 0.9], [1, 0, 0, 0], now_s=0.0)
    assert info.value.code is ErrorCode.UNREACHABLE
    np.testing.assert_array_equal(far.T_world_target, START)


def test_twist_above_the_caps_is_refused() -> None:
    t = make_target()
    for lin, ang in (([0.3, 0, 0], [0, 0, 0]), ([0, 0, 0], [0, 0, 1.5])):
        with pytest.raises(ProtocolError) as info:
            t.set_twist(lin, ang, now_s=0.0)
        assert info.value.code is ErrorCode.TOO_FAST
    assert not t.twist_active


@settings(max_examples=40, deadline=None)
@given(
    v=st.lists(st.floats(-0.14, 0.14), min_size=3, max_size=3),
    w=st.lists(st.floats(-0.55, 0.55), min_size=3, max_size=3),
)
def test_twist_integrates_until_the_deadman_expires(v: list[float], w: list[float]) -> None:
    t = make_target()
    t.step(0.0)
    t.set_twist(v, w, now_s=0.0)
    for k in range(1, 40):  # 0.7 s of 18 ms steps; the twist lasts only twist_timeout_s = 0.2 s
        t.step(k * 0.018)
    np.testing.assert_allclose(t.position, START[:3, 3] + np.array(v) * 0.2, atol=1e-9)
    angle = float(quat_angle_between(t.orientation_wxyz, [1, 0, 0, 0]))
    assert angle == pytest.approx(np.linalg.norm(w) * 0.2, abs=1e-9)
    assert not t.twist_active


def test_a_stall_of_the_service_does_not_carry_the_target_ahead_of_the_arms() -> None:
    """Steps 100 ms apart (the process was descheduled; the arms were not commanded either): each integrates
    at most MAX_STEP_PERIODS comm periods of the twist, so the target resumes from where it was."""
    from server.teleop.operator_target import MAX_STEP_PERIODS

    t = make_target()
    t.step(0.0)
    t.set_twist([0.1, 0.0, 0.0], [0.0, 0.0, 0.0], now_s=0.0)
    t.step(0.1)
    np.testing.assert_allclose(t.position, START[:3, 3] + [0.1 * MAX_STEP_PERIODS * 0.018, 0.0, 0.0], atol=1e-12)
    t.step(0.118)  # back on time: a whole period again
    np.testing.assert_allclose(
        t.position, START[:3, 3] + [0.1 * (MAX_STEP_PERIODS + 1) * 0.018, 0.0, 0.0], atol=1e-12
    )


def test_twist_stops_at_the_workspace_edge() -> None:
    t = make_target()
    t.step(0.0)
    for k in range(200):  # keep the deadman alive: 0.2 m/s outward for 3.6 s
        t.set_twist([0.2, 0, 0], [0, 0, 0], now_s=k * 0.018)
        t.step(k * 0.018 + 0.009)
    assert t.at_workspace_edge
    assert inside_ball(t.T_world_target)


def test_hold_refuses_motion_and_resume_restarts_from_the_object() -> None:
    t = make_target()
    t.hold("operator")
    with pytest.raises(ProtocolError) as info:
        t.set_twist([0.1, 0, 0], [0, 0, 0], now_s=0.0)
    assert info.value.code is ErrorCode.HELD
    T_object = pose_matrix([0.52, 0.01, 0.5], [1, 0, 0, 0])
    t.resume(T_object, now_s=1.0)
    assert not t.held
    np.testing.assert_allclose(t.T_world_target, T_object, atol=1e-12)


def test_latency_is_timed_from_the_oldest_command_a_tick_carries() -> None:
    """Two twists between ticks: the first waited longer, and the service's latency must count that wait."""
    t = make_target()
    assert t.take_unsent_since() is None
    t.set_twist([0.01, 0, 0], [0, 0, 0], now_s=1.000)
    t.set_twist([0.02, 0, 0], [0, 0, 0], now_s=1.010)
    t.step(1.018)
    assert t.take_unsent_since() == 1.000
    assert t.take_unsent_since() is None  # the next tick carries nothing new
    with pytest.raises(ProtocolError):
        t.set_twist([0.3, 0, 0], [0, 0, 0], now_s=1.020)  # refused: not a change, nothing to time
    assert t.take_unsent_since() is None
