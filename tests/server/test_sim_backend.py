"""The simulated RX60: tracks within speed limits, reports every T_c, refuses bad commands, faults."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from config.schema import GripperConfig, RobotConfig, SimBackendConfig
from server.backends import JointLimits, make_backend
from server.backends.arm_backend import GripperState
from server.backends.sim_backend import JointCommandError, SimBackend

LIMITS = JointLimits.from_robot(RobotConfig(id="R1"))


def make_sim(period_s: float = 0.018, **kw: object) -> SimBackend:
    return SimBackend(
        "R1",
        SimBackendConfig(feedback_period_s=period_s),
        q_initial=np.zeros(6),
        q_lower=LIMITS.q_lower,
        q_upper=LIMITS.q_upper,
        v_max=LIMITS.v_max,
        gripper=GripperConfig(close_time_s=0.05, open_time_s=0.05),
        comm_period_s=period_s,
        **kw,  # type: ignore[arg-type]
    )


def test_limits_come_from_the_urdf_with_speed_scale() -> None:
    half = JointLimits.from_robot(RobotConfig(id="R1", speed_scale=0.5))
    assert LIMITS.q_upper[0] == pytest.approx(2.7925)
    assert np.degrees(LIMITS.v_max[0]) == pytest.approx(287.0, abs=0.01)
    np.testing.assert_allclose(half.v_max, 0.5 * LIMITS.v_max)


@settings(max_examples=50, deadline=None)
@given(
    target=st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
    dts=st.lists(st.floats(0.001, 0.05), min_size=1, max_size=30),
)
def test_step_never_exceeds_speed_limits_and_converges(target: list[float], dts: list[float]) -> None:
    sim = make_sim()
    asyncio.run(sim.send_joint_command(np.array(target)))
    q_prev = np.zeros(6)
    for dt in dts:
        sim.step(dt)
        q = sim._q
        assert np.all(np.abs(q - q_prev) <= LIMITS.v_max * dt + 1e-12)
        assert np.all(q >= LIMITS.q_lower)
        assert np.all(q <= LIMITS.q_upper)
        q_prev = q.copy()
    sim.step(10.0)
    np.testing.assert_allclose(sim._q, target, atol=1e-12)


def test_refuses_bad_commands_and_keeps_the_old_one() -> None:
    sim = make_sim()
    for bad in (np.full(6, np.nan), np.zeros(5), np.array([3.0, 0, 0, 0, 0, 0])):
        with pytest.raises(JointCommandError):
            asyncio.run(sim.send_joint_command(bad))
    np.testing.assert_array_equal(sim.q_command, np.zeros(6))


def test_reports_every_period_and_tracks() -> None:
    asyncio.run(_test_reports_every_period_and_tracks())


async def _test_reports_every_period_and_tracks() -> None:
    sim = make_sim()
    await sim.start()
    try:
        times = []
        target = np.array([0.05, -0.05, 0.05, 0.1, -0.1, 0.2])
        await sim.send_joint_command(target)
        last = None
        while len(times) < 10:
            fb = sim.feedback()
            assert fb is not None
            if fb.time_s != last:
                times.append(fb.time_s)
                last = fb.time_s
            await asyncio.sleep(0.002)
        periods = np.diff(times)
        assert np.median(periods) == pytest.approx(0.018, abs=0.004)
        fb = sim.feedback()
        assert fb is not None
        np.testing.assert_allclose(fb.q, target, atol=1e-9)  # 0.2 rad at ≥ 5 rad/s: reached in < 50 ms
        assert sim.status().connected
        assert not sim.status().faulted
    finally:
        await sim.stop()


def test_fault_switches() -> None:
    asyncio.run(_test_fault_switches())


async def _test_fault_switches() -> None:
    sim = make_sim()
    await sim.start()
    try:
        sim.fail_link()
        st_ = sim.status()
        assert not st_.connected
        assert st_.faulted
        assert st_.reason == "link lost"
        before = sim.feedback()
        await sim.send_joint_command(np.full(6, 0.1))  # not delivered
        await asyncio.sleep(0.05)
        assert sim.feedback() is before
        np.testing.assert_array_equal(sim.q_command, np.zeros(6))
        sim.clear_faults()
        sim.freeze()
        await asyncio.sleep(0.03)
        frozen = sim.feedback()
        await asyncio.sleep(0.05)
        assert sim.feedback() is frozen
        assert sim.status().connected
        sim.clear_faults()
        sim.raise_error("J3 over-torque")
        assert sim.status().faulted
        assert sim.status().reason == "J3 over-torque"
    finally:
        await sim.stop()


def test_gripper_takes_its_stroke_time() -> None:
    asyncio.run(_test_gripper_takes_its_stroke_time())


async def _test_gripper_takes_its_stroke_time() -> None:
    sim = make_sim()
    assert sim.gripper.state is GripperState.OPEN
    await sim.gripper.set_closed(True)
    assert sim.gripper.state is GripperState.CLOSING
    await asyncio.sleep(0.07)
    assert sim.gripper.state is GripperState.CLOSED


def test_make_backend_picks_sim_by_kind() -> None:
    robot = RobotConfig(id="R2", home_q=(0.1, 0, 0, 0, 0, 0))
    backend = make_backend(robot, LIMITS, GripperConfig(), 0.018, gripper_closed=True)
    assert isinstance(backend, SimBackend)
    assert backend.robot_id == "R2"
    assert backend.gripper.state is GripperState.CLOSED
    np.testing.assert_array_equal(backend.q_command, [0.1, 0, 0, 0, 0, 0])


def test_the_simulated_drives_keep_the_acceleration_limits_and_a_hold_brakes() -> None:
    """The simulated arm cannot do what the real one cannot: a far command from rest ramps up at a_max (it
    does not jump to v_max), a command stream within the limits is followed exactly, and a hold at full
    speed brakes along the stop at a_max instead of stopping dead."""
    from robots.planning.joint_acceleration import braking_path, segment_commands

    dt = 0.018
    a_max = JointLimits.from_robot(RobotConfig(id="R1", acceleration_limits=True)).a_max
    assert np.all(np.isfinite(a_max))
    sim = make_sim(a_max=a_max)
    goal = np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    asyncio.run(sim.send_joint_command(goal))  # the whole way in one command
    v_prev = np.zeros(6)
    q_prev = np.zeros(6)
    for _ in range(80):
        sim.step(dt)
        v = (sim._q - q_prev) / dt
        assert np.all(np.abs(v - v_prev) <= a_max * dt + 1e-9)
        assert np.all(np.abs(v) <= LIMITS.v_max + 1e-9)
        q_prev, v_prev = sim._q.copy(), v
    np.testing.assert_allclose(sim._q, goal, atol=1e-9)  # it arrives, at rest, without overshooting
    # a stream within the limits (a straight segment from rest to rest) is followed exactly
    sim = make_sim(a_max=a_max)
    for q in segment_commands(np.zeros(6), goal, LIMITS.v_max, a_max, dt):
        asyncio.run(sim.send_joint_command(q))
        sim.step(dt)
        np.testing.assert_allclose(sim._q, q, atol=1e-12)
    # a hold at full speed: the stop at a_max
    sim = make_sim(a_max=a_max)
    far = np.array([2.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    for q in segment_commands(np.zeros(6), far, LIMITS.v_max, a_max, dt)[:25]:
        asyncio.run(sim.send_joint_command(q))
        sim.step(dt)
    v = sim._v.copy()
    assert v[0] == pytest.approx(LIMITS.v_max[0])
    expected = braking_path(sim._q, v, a_max, dt)
    asyncio.run(sim.hold())
    for row in expected:
        sim.step(dt)
        np.testing.assert_allclose(sim._q, row, atol=1e-9)
    sim.step(dt)
    np.testing.assert_allclose(sim._q, expected[-1], atol=1e-12)  # at rest where the stop ends
