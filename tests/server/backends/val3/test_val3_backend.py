"""Val3Backend against the controller emulator on loopback (ephemeral ports)."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Coroutine
from typing import Any

import numpy as np
import pytest

from config.schema import GripperConfig, Val3BackendConfig
from server.backends.val3.controller_emulator import ControllerEmulator
from server.backends.val3.rx60_controller import RX60_NOMINAL_SPEED_RAD_S
from server.backends.val3.simple_message import ReplyCode, SpecialSeq
from server.backends.val3.val3_backend import (
    BackendNotReadyError,
    JointCommandOutOfLimitsError,
    Val3Backend,
)

T_C = 0.018  # [s]
Q_LOWER = np.array([-2.7925, -2.2, -2.3475, -3.1, -1.9, -3.1])  # the URDF's limits [rad]
Q_UPPER = np.array([2.7925, 2.2, 2.3292, 3.1, 2.1, 3.1])
STOP = int(SpecialSeq.STOP_TRAJECTORY)


def run(coro: Coroutine[Any, Any, None]) -> None:
    asyncio.run(asyncio.wait_for(coro, 30.0))


async def until(pred: Callable[[], bool], timeout_s: float = 2.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.005)


async def make(
    emulator_kwargs: dict[str, Any] | None = None, **config: Any
) -> tuple[ControllerEmulator, Val3Backend]:
    emulator = ControllerEmulator(0, 0, q_initial=np.zeros(6), **(emulator_kwargs or {}))
    await emulator.start()
    cfg = Val3BackendConfig.model_validate(
        {
            "motion_port": emulator.motion_port,
            "state_port": emulator.state_port,
            "reconnect_backoff_s": (0.05, 0.2),
            **config,
        }
    )
    backend = Val3Backend(
        "R1",
        cfg,
        q_lower=Q_LOWER,
        q_upper=Q_UPPER,
        v_max=RX60_NOMINAL_SPEED_RAD_S,
        gripper=GripperConfig.model_validate({}),
        comm_period_s=T_C,
    )
    await backend.start()
    return emulator, backend


@contextlib.asynccontextmanager
async def connected(
    emulator_kwargs: dict[str, Any] | None = None, **config: Any
) -> AsyncIterator[tuple[ControllerEmulator, Val3Backend]]:
    """A started emulator and a backend connected to it, both stopped on the way out."""
    emulator, backend = await make(emulator_kwargs, **config)
    try:
        yield emulator, backend
    finally:
        await backend.stop()
        await emulator.stop()


async def stream(
    backend: Val3Backend, targets: np.ndarray, *, check: Callable[[], Awaitable[None]] | None = None
) -> None:
    """Send one target every T_c, like the service loop."""
    for q in targets:
        await backend.send_joint_command(q)
        await asyncio.sleep(T_C)
        if check is not None:
            await check()


def _q(backend: Val3Backend) -> np.ndarray:
    fb = backend.feedback()
    assert fb is not None
    return fb.q


def ramp(q_from: np.ndarray, q_to: np.ndarray, n: int) -> np.ndarray:
    return q_from + np.linspace(0.0, 1.0, n)[:, None] * (q_to - q_from)


def test_points_arrive_in_order_within_limits_and_feedback_follows() -> None:
    async def go() -> None:
        async with connected() as (emulator, backend):
            assert not backend.status().faulted
            fb0 = backend.feedback()
            assert fb0 is not None
            np.testing.assert_allclose(fb0.q, 0.0)
            # the first request of a session is a STOP: nothing an earlier session left runs
            assert [p.seq for p in emulator.received] == [STOP]
            # 0.36 s ramp of joint 1 by 0.3 rad and joint 3 by −0.2 rad (≈ 0.83 rad/s, well under nominal)
            goal = np.array([0.3, 0.0, -0.2, 0.0, 0.1, 0.0])
            await stream(backend, ramp(np.zeros(6), goal, 20))
            await until(lambda: np.allclose(emulator.q, goal, atol=1e-6), 1.0, "the emulator to reach the goal")
            await until(lambda: np.allclose(_q(backend), goal, atol=1e-6), 0.2, "feedback")
            points = [p for p in emulator.received if p.seq >= 0]
            assert len(points) >= 15  # nearly every target got sent: the moves keep pace
            assert [p.seq for p in points] == sorted(p.seq for p in points)
            assert all(p.reply == ReplyCode.SUCCESS for p in points)
            Q = np.array([p.q for p in points])
            assert np.all(Q >= Q_LOWER)
            assert np.all(Q <= Q_UPPER)
            # joint-1 positions increase monotonically: in order, no stale point re-sent
            assert np.all(np.diff(Q[:, 0]) > 0)
            np.testing.assert_allclose(Q[-1], goal, atol=1e-6)
            # small steps → small velocity fractions, never the 100 % a naive client would send
            assert float(np.median([p.velocity for p in points])) < 0.2  # median: a host stall makes one step big
            assert emulator.max_buffer_occupancy <= 3
            await until(lambda: backend.status().in_motion is False, 0.3, "STATUS in_motion false")

    run(go())


def test_large_steps_are_paced_not_queued() -> None:
    async def go() -> None:
        async with connected() as (emulator, backend):
            # 1 rad on joint 1 every T_c: at 287 deg/s each move takes 0.2 s ≫ T_c; velocity clamps at 1
            targets = np.zeros((25, 6))
            targets[:, 0] = np.where(np.arange(25) % 2 == 0, 1.0, -1.0)
            await stream(backend, targets)
            points = [p for p in emulator.received if p.seq >= 0]
            assert not any(p.reply == ReplyCode.FAILURE for p in points)
            assert emulator.max_buffer_occupancy <= 3  # superseded targets dropped: the buffer never fills
            assert len(points) < 10
            # a 1-2 rad move cannot finish in T_c: full speed; a repeat of the last point needs no motion
            q_prev = np.zeros(6)
            for p in points:
                moving = not np.allclose(p.q, q_prev)
                assert p.velocity == pytest.approx(1.0 if moving else 0.01)
                q_prev = p.q
            assert not backend.status().faulted

    run(go())


def test_hold_sends_stop_and_motion_stops() -> None:
    async def go() -> None:
        async with connected() as (emulator, backend):
            await backend.send_joint_command(np.array([2.0, 0, 0, 0, 0, 0]))  # a 0.4 s move at 100 %
            await until(lambda: emulator.q[0] > 0.2, 3.0, "motion")
            await backend.hold()
            assert emulator.received[-1].seq == STOP
            q_held = emulator.q
            await asyncio.sleep(0.1)
            np.testing.assert_allclose(emulator.q, q_held)
            # stopped short of the goal (a host stall between the two lines above may let it run on, not arrive)
            assert q_held[0] < 2.0 - 0.05
            # a new command resumes motion from where the arm is
            await backend.send_joint_command(q_held + np.array([0.01, 0, 0, 0, 0, 0]))
            await until(lambda: emulator.q[0] > q_held[0] + 0.009, 3.0, "resumed motion")

    run(go())


def test_out_of_limits_and_bad_commands_are_refused_and_nothing_sent() -> None:
    async def go() -> None:
        async with connected() as (emulator, backend):
            n = len(emulator.received)
            q = np.zeros(6)
            q[3] = 3.2  # inside the controller's ±270° but outside the service's ±3.1 rad
            with pytest.raises(JointCommandOutOfLimitsError) as err:
                await backend.send_joint_command(q)
            assert err.value.joint == 3
            with pytest.raises(ValueError, match="finite"):
                await backend.send_joint_command(np.full(6, np.nan))
            with pytest.raises(ValueError, match="shape"):
                await backend.send_joint_command(np.zeros(7))
            await asyncio.sleep(0.05)
            assert len(emulator.received) == n
            assert not backend.status().faulted

    run(go())


def test_failure_reply_faults_and_recovers_after_reconnect() -> None:
    async def go() -> None:
        async with connected() as (emulator, backend):
            emulator.fail_requests()
            await backend.send_joint_command(np.full(6, 0.01))
            await until(lambda: backend.status().faulted, 1.0, "fault")
            assert "FAILURE" in (backend.status().reason or "")
            assert any("FAILURE" in f.reason for f in backend.fault_log)
            with pytest.raises(BackendNotReadyError):
                await backend.send_joint_command(np.zeros(6))
            emulator.fail_requests(False)
            await until(lambda: not backend.status().faulted, 2.0, "recovery")
            # after the fault: a STOP, a fresh session's STOP, and the failed point is never replayed
            after = emulator.received[-1]
            assert after.seq == STOP
            assert sum(1 for p in emulator.received if p.seq >= 0) == 1

    run(go())


def test_buffer_full_failure_is_handled() -> None:
    async def go() -> None:
        # the pendant's speed override at 5 %: the arm runs 20× slower than the backend's pacing expects,
        # so points pile up in the 10-slot buffer until the driver answers FAILURE
        async with connected({"speed_override": 0.05}) as (emulator, backend):
            targets = ramp(np.zeros(6), np.array([0.5, 0, 0, 0, 0, 0]), 40)
            with pytest.raises(BackendNotReadyError):
                await stream(backend, targets)
            assert emulator.max_buffer_occupancy == 10
            failed = [p for p in emulator.received if p.reply == ReplyCode.FAILURE]
            assert failed
            assert failed[0].buffer_occupancy == 10
            assert backend.status().faulted
            # the backend held: a STOP follows the FAILURE and the arm stops
            assert emulator.received[emulator.received.index(failed[0]) + 1].seq == STOP
            q_held = emulator.q
            await asyncio.sleep(0.06)
            np.testing.assert_allclose(emulator.q, q_held)

    run(go())


@pytest.mark.parametrize(
    ("garbage", "link"),
    [
        (b"\xff\xff\xff\x7f", "state"),  # absurd length prefix
        (b"\x38\x00\x00\x00" + b"\x63\x00\x00\x00" * 14, "state"),  # unknown msg_type 99
        (b"\x40\x00\x00\x00\x0b\x00\x00\x00\x01\x00\x00\x00" + bytes(52), "state"),  # JOINT_TRAJ_PT on state
    ],
)
def test_garbage_from_the_controller_faults_and_resets(garbage: bytes, link: str) -> None:
    async def go() -> None:
        async with connected() as (emulator, backend):
            n_faults = len(backend.fault_log)
            emulator.send_garbage(garbage, link="state")
            await until(lambda: len(backend.fault_log) > n_faults, 0.5, "fault")
            assert "state port" in backend.fault_log[-1].reason
            await until(lambda: not backend.status().faulted, 2.0, "reconnection")
            assert emulator.state_clients == 1

    run(go())


def test_a_dead_state_link_stops_the_stream_at_once_even_while_commands_keep_coming() -> None:
    """The state reader dies on garbage while the service keeps sending a command every T_c (each one wakes
    the sender): the backend reports the fault within a few periods and sends no point on the dead session.
    (Python 3.11's ``asyncio.wait_for`` used to swallow the sender's cancellation about one time in four here,
    and the sender streamed on with no feedback watchdog until shutdown.)"""

    async def go() -> None:
        async with connected() as (emulator, backend):
            for attempt in range(8):
                await until(lambda: not backend.status().faulted, 2.0, "link ready")
                q0 = _q(backend)
                k = 0
                for k in range(1, 6):  # moving: the sender is pacing on the controller's queue
                    await backend.send_joint_command(q0 + 0.002 * k)
                    await asyncio.sleep(T_C)
                n_faults = len(backend.fault_log)
                emulator.send_garbage(b"\xff" * 16, link="state")
                t_garbage = time.monotonic()
                faulted_at: float | None = None
                while time.monotonic() - t_garbage < 0.5:
                    with contextlib.suppress(BackendNotReadyError):
                        await backend.send_joint_command(q0 + 0.002 * (k + 1))  # the service does not stop
                    k += 1
                    if faulted_at is None and backend.status().faulted:
                        faulted_at = time.monotonic()
                        # the cause, from the first moment (not "waiting for feedback" while it unwinds)
                        assert "bad frame on state port" in (backend.status().reason or ""), backend.status()
                    await asyncio.sleep(T_C)
                assert faulted_at is not None, attempt
                assert faulted_at - t_garbage < 0.2, (attempt, faulted_at - t_garbage)
                assert len(backend.fault_log) > n_faults
                assert "state port" in backend.fault_log[n_faults].reason
                # the session that had the garbage sent nothing once the garbage was in: at most the one point
                # already in flight, then the new session's STOP
                late = [p.seq for p in emulator.received if p.time_s >= t_garbage]
                assert any(seq < 0 for seq in late), late  # a new session started (with STOP)
                before_stop = late[: next(i for i, seq in enumerate(late) if seq < 0)]
                assert len(before_stop) <= 1, before_stop

    run(go())


def test_garbage_reply_on_motion_port_faults() -> None:
    async def go() -> None:
        async with connected() as (emulator, backend):
            emulator.send_garbage(b"\x05\x00\x00\x00garbage", link="motion")
            await backend.send_joint_command(np.full(6, 0.01))
            await until(lambda: backend.status().faulted, 1.0, "fault")
            assert "motion port" in (backend.status().reason or "")
            await until(lambda: not backend.status().faulted, 2.0, "reconnection")

    run(go())


def test_emulator_killed_mid_motion_then_restarted() -> None:
    async def go() -> None:
        emulator, backend = await make()
        try:
            await backend.send_joint_command(np.array([1.5, 0, 0, 0, 0, 0]))
            await until(lambda: emulator.q[0] > 0.2, 1.0, "motion")
            await backend.send_joint_command(np.array([1.5, 0.5, 0, 0, 0, 0]))  # pending, never to be sent
            await emulator.stop()
            await until(lambda: backend.status().faulted and not backend.status().connected, 0.5, "fault")
            q_stopped = emulator.q
            await asyncio.sleep(0.3)  # a few failed reconnection attempts (back-off 0.05 → 0.2 s)
            assert backend.status().faulted
            with pytest.raises(BackendNotReadyError):
                await backend.send_joint_command(np.zeros(6))
            # the controller is back on the same ports, where the arm stopped
            revived = ControllerEmulator(emulator.motion_port, emulator.state_port, q_initial=q_stopped)
            await revived.start()
            try:
                await until(lambda: not backend.status().faulted, 2.0, "reconnection")
                fb = backend.feedback()
                assert fb is not None
                np.testing.assert_allclose(fb.q, q_stopped, atol=1e-6)
                # fresh: younger than the feedback timeout (the driver reports every 20 ms; the loop may be late)
                assert time.monotonic() - fb.time_s < backend.config.feedback_timeout_s
                await asyncio.sleep(0.1)
                assert [p.seq for p in revived.received] == [STOP]  # nothing stale replayed
                np.testing.assert_allclose(revived.q, q_stopped)
                await backend.send_joint_command(q_stopped + 0.01)
                await until(lambda: len(revived.received) == 2, 0.5, "a fresh point")
                assert revived.received[1].reply == ReplyCode.SUCCESS
            finally:
                await backend.stop()
                await revived.stop()
        finally:
            await backend.stop()

    run(go())


def test_stop_feedback_faults_within_feedback_timeout() -> None:
    async def go() -> None:
        async with connected(feedback_timeout_s=0.1) as (emulator, backend):
            emulator.stop_feedback()
            t0 = time.monotonic()
            await until(lambda: backend.status().faulted, 1.0, "fault")
            assert time.monotonic() - t0 < 0.1 + 0.2  # timeout + tick + stalls of a shared host
            # silence faults it; after a reconnect attempt the reason may already read "waiting for feedback"
            assert any(w in (backend.status().reason or "") for w in ("no feedback", "waiting for feedback"))
            emulator.clear_faults()
            await until(lambda: not backend.status().faulted, 2.0, "recovery")

    run(go())


def test_e_stop_faults_with_reason_and_clears() -> None:
    async def go() -> None:
        async with connected() as (emulator, backend):
            await backend.send_joint_command(np.array([1.0, 0, 0, 0, 0, 0]))
            await until(lambda: emulator.q[0] > 0.1, 1.0, "motion")
            emulator.e_stop()
            await until(lambda: backend.status().faulted, 0.3, "fault")  # STATUS comes at 10 Hz
            reason = backend.status().reason or ""
            assert "e-stop" in reason
            assert "drives off" in reason
            assert backend.status().connected
            with pytest.raises(BackendNotReadyError):
                await backend.send_joint_command(np.zeros(6))
            emulator.clear_faults()
            await until(lambda: not backend.status().faulted, 0.5, "e-stop released")
            q = emulator.q
            await asyncio.sleep(0.1)
            np.testing.assert_allclose(emulator.q, q)  # nothing resumed by itself

    run(go())


def test_start_without_a_controller_returns_faulted() -> None:
    async def go() -> None:
        cfg = Val3BackendConfig.model_validate(
            {"motion_port": 1, "state_port": 2, "reconnect_backoff_s": (0.05, 0.1)}
        )
        backend = Val3Backend(
            "R2",
            cfg,
            q_lower=Q_LOWER,
            q_upper=Q_UPPER,
            v_max=RX60_NOMINAL_SPEED_RAD_S,
            gripper=GripperConfig.model_validate({}),
            comm_period_s=T_C,
        )
        await backend.start()
        status = backend.status()
        assert status.faulted
        assert not status.connected
        assert "cannot connect" in (status.reason or "")
        assert backend.feedback() is None
        await backend.stop()

    run(go())
