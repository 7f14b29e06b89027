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


# ---------------------------------------------------------------------- pose streams that saturate

TC = 0.018
"""TimingConfig's default comm period T_c [s]."""


def _stream(t: OperatorTarget, poses: list[list[float]], *, k0: int = 0) -> list[ErrorCode]:
    """One pose (x, y, z, identity orientation) per T_c, each followed by a step; the refusals' codes."""
    codes = []
    for k, p in enumerate(poses, start=k0):
        try:
            t.set_pose(p, [1, 0, 0, 0], now_s=k * TC)
        except ProtocolError as e:
            codes.append(e.code)
        t.step((k + 1) * TC)
    return codes


def test_a_pose_farther_than_one_step_moves_the_target_at_the_speed_caps() -> None:
    t = make_target(max_step_m=0.05, max_linear_speed=0.25, max_angular_speed=1.0)
    t.step(0.0)
    t.set_pose([0.54, 0.0, 0.5], [1, 0, 0, 0], now_s=0.0)
    t.step(TC)
    np.testing.assert_allclose(t.position, [0.5 + 0.25 * TC, 0.0, 0.5], atol=1e-12)  # one step at 0.25 m/s
    for k in range(2, 10):
        t.step(k * TC)
    np.testing.assert_allclose(t.position, [0.54, 0.0, 0.5], atol=1e-12)  # 40 mm in 9 steps of 4.5 mm
    assert not t.goal_active
    # a rotation: one step of max_angular_speed·T_c, position and orientation on the same straight line
    q_goal = [np.cos(0.2), 0.0, 0.0, np.sin(0.2)]  # 0.4 rad about z
    t.set_pose([0.55, 0.0, 0.5], q_goal, now_s=9 * TC)
    t.step(10 * TC)
    assert float(quat_angle_between(t.orientation_wxyz, [1, 0, 0, 0])) == pytest.approx(1.0 * TC, abs=1e-12)
    assert t.position[0] - 0.54 == pytest.approx(0.01 * TC / 0.4, abs=1e-12)


def test_jump_is_measured_from_the_clients_previous_pose_not_from_a_lagging_target() -> None:
    """A stream at 1.1 m/s (20 mm per T_c, far above the 0.25 m/s cap): the target lags ever more, every pose
    is accepted; only a discontinuity of the stream itself is a jump."""
    t = make_target(max_step_m=0.05)
    t.step(0.0)
    poses = [[0.5 + 0.02 * (k + 1), 0.0, 0.5] for k in range(12)]
    assert _stream(t, poses) == []
    lag = poses[-1][0] - t.position[0]
    assert lag > 0.15  # three max_steps behind the stream, yet no jump
    with pytest.raises(ProtocolError) as info:
        t.set_pose([poses[-1][0] + 0.06, 0.0, 0.5], [1, 0, 0, 0], now_s=12 * TC)
    assert info.value.code is ErrorCode.JUMP
    assert "previous pose" in info.value.message
    assert _stream(t, [[poses[-1][0] + 0.01, 0.0, 0.5]], k0=13) == []  # the stream goes on


def test_unreachable_stops_the_target_and_the_stream_goes_on_when_poses_come_back_within_reach() -> None:
    """Beyond x = 0.6 is out of reach while ``blocked`` (an arm busy in a handover); the stream goes on to
    x = 0.8, refused as unreachable, the target stopped at the last reachable pose; once reach is back the
    next poses are accepted, 200 mm from the stopped target, and the target follows them."""
    blocked = {"on": True}

    def reach(T: np.ndarray) -> bool:
        return inside_ball(T) and not (blocked["on"] and T[0, 3] > 0.6)

    t = OperatorTarget(ServerConfig(max_step_m=0.05), TimingConfig(), T_world_target=START, reachable=reach)
    t.step(0.0)
    out = [[0.5 + 0.01 * (k + 1), 0.0, 0.5] for k in range(30)]  # to x = 0.8, 10 mm per T_c (0.56 m/s)
    codes = _stream(t, out)
    for _ in range(60):  # the target catches up as far as reach allows
        t.step(t._last_step_s + TC)  # type: ignore[operator]
    assert codes == [ErrorCode.UNREACHABLE] * 20  # exactly the poses beyond 0.6
    assert t.position[0] == pytest.approx(0.6, abs=1e-9)
    blocked["on"] = False
    k0 = round(t._last_step_s / TC)  # type: ignore[operator]
    back = [[0.79 - 0.002 * k, 0.0, 0.5] for k in range(5)]
    assert _stream(t, back, k0=k0) == []
    for _ in range(60):
        t.step(t._last_step_s + TC)  # type: ignore[operator]
    np.testing.assert_allclose(t.position, back[-1], atol=1e-12)


def test_the_target_never_runs_more_than_the_lead_bound_ahead_of_the_object() -> None:
    """The object does not move (no arm can follow): neither a twist nor a pose stream carries the target
    more than max_lead ahead of it; once the object catches up the target goes on."""
    t = make_target(max_step_m=0.05, max_lead_m=0.05, max_lead_rad=0.5)
    t.step(0.0, T_world_object=START)
    for k in range(100):  # 0.2 m/s and 0.8 rad/s for 1.8 s: 0.36 m and 1.44 rad if nothing held it back
        t.set_twist([0.2, 0, 0], [0, 0, 0.8], now_s=k * TC)
        t.step(k * TC + 0.009, T_world_object=START)
    lead_m = float(np.linalg.norm(t.position - START[:3, 3]))
    lead_rad = float(quat_angle_between(t.orientation_wxyz, [1, 0, 0, 0]))
    assert lead_m <= 0.05 + 1e-12
    assert lead_rad <= 0.5 + 1e-12
    assert lead_m > 0.05 - 0.2 * 2 * TC or lead_rad > 0.5 - 0.8 * 2 * TC  # it did go up to the bound
    assert t.waiting_for_object
    # a pose stream likewise, with the object following at 0.1 m/s only
    t = make_target(max_step_m=0.05, max_lead_m=0.05)
    t.step(0.0, T_world_object=START)
    worst = 0.0
    for k in range(60):
        T_object = pose_matrix([0.5 + 0.1 * k * TC, 0.0, 0.5], [1, 0, 0, 0])
        t.set_pose([0.5 + 0.0045 * (k + 1), 0.0, 0.5], [1, 0, 0, 0], now_s=k * TC)
        t.step((k + 1) * TC, T_world_object=T_object)
        worst = max(worst, t.position[0] - T_object[0, 3])
    assert worst <= 0.05 + 1e-12
    assert t.position[0] > 0.5 + 0.1 * 59 * TC  # it kept going with the object
