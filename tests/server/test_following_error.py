"""The following-error watchdog: a blocked or slowed arm faults within its bound, a following one never does,
and a stall of the service's own process (SIGSTOP 200 ms) does not trip it."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
import yaml

from config.loader import load_cell
from server.backends.val3.emulated_cell import EmulatedControllers
from server.runtime.following_error import TOLERANCE_RAD, TRIP_PERIODS, FollowingErrorWatchdog
from server.teleop.client import TeleopClient
from tests.server.service_harness import TOKEN, running_service

T_C = 0.018
V = 0.5  # commanded joint speed [rad/s]


def _drive(watchdog: FollowingErrorWatchdog, measured: object, *, seconds: float) -> float | None:
    """Command joint 1 at ``speed`` for ``seconds`` every T_c; ``measured(t, q_cmd)`` is the arm. The time
    of the trip, or None."""
    q0 = np.zeros(6)
    for k in range(int(seconds / T_C)):
        t = k * T_C
        q_cmd = q0.copy()
        q_cmd[0] = V * t
        q_meas = measured(t, q_cmd)  # type: ignore[operator]
        if watchdog.check("R1", t, q_meas, now_s=t) is not None:
            return t
        watchdog.command_sent("R1", t, q_cmd, q_meas)
    return None


def test_an_arm_that_follows_with_lag_never_trips() -> None:
    wd = FollowingErrorWatchdog(["R1"], comm_period_s=T_C)

    def lagging(t: float, q_cmd: np.ndarray) -> np.ndarray:  # trails by 3 periods, the servo's own lag
        q = q_cmd.copy()
        q[0] = max(0.0, V * (t - 3 * T_C))
        return q

    assert _drive(wd, lagging, seconds=3.0) is None


def test_a_blocked_arm_trips_within_its_bound_and_stays_faulted() -> None:
    wd = FollowingErrorWatchdog(["R1"], comm_period_s=T_C)
    t_block = 1.0

    def blocked(t: float, q_cmd: np.ndarray) -> np.ndarray:
        q = q_cmd.copy()
        q[0] = V * min(t, t_block)
        return q

    t_trip = _drive(wd, blocked, seconds=3.0)
    assert t_trip is not None
    bound = wd.lag_s + TOLERANCE_RAD / V + (TRIP_PERIODS + 1) * T_C
    assert 0.0 < t_trip - t_block <= bound
    assert t_trip - t_block < 0.5
    reason = wd.fault("R1")
    assert reason is not None
    assert "following error" in reason
    assert "joint 1" in reason
    assert wd.clear_faults() == ["R1"]
    assert wd.fault("R1") is None


def test_a_speed_override_below_100_percent_trips() -> None:
    wd = FollowingErrorWatchdog(["R1"], comm_period_s=T_C)

    def slowed(t: float, q_cmd: np.ndarray) -> np.ndarray:  # the pendant at 50 %
        q = q_cmd.copy()
        q[0] = 0.5 * V * t
        return q

    t_trip = _drive(wd, slowed, seconds=3.0)
    assert t_trip is not None
    assert t_trip < 1.0


def test_a_stalled_process_restarts_the_count() -> None:
    """Two frames over the tolerance, then a gap longer than STALL_S: the count starts again."""
    wd = FollowingErrorWatchdog(["R1"], comm_period_s=T_C)
    q_far = np.full(6, 1.0)
    wd.command_sent("R1", 0.0, np.zeros(6), np.zeros(6))
    t = 1.0
    for _ in range(TRIP_PERIODS - 1):
        assert wd.check("R1", t, q_far, now_s=t) is None
        t += T_C
    t += 0.2  # this process was stopped
    assert wd.check("R1", t, q_far, now_s=t) is None
    for _ in range(TRIP_PERIODS - 2):
        t += T_C
        assert wd.check("R1", t, q_far, now_s=t) is None
    t += T_C
    assert wd.check("R1", t, q_far, now_s=t) is not None


def test_a_blocked_holder_holds_the_service_within_half_a_second() -> None:
    with running_service(load_cell("inspection")) as (url, app):
        svc = app.state.service  # type: ignore[attr-defined]

        async def scenario() -> float:
            async with TeleopClient.connect(url, token=TOKEN) as op:
                if (await op.fresh_state()).held:
                    await op.resume()
                async with op.twist_stream() as twist:
                    # a turn in place: the holder's commands keep moving it (a carry toward R2 at 0.08 m/s would
                    # bring the camera's view onto R2's approaching fingers, and the guard holds the object still:
                    # a held arm is not commanded to move, so there is no following error to find)
                    twist.set(linear=(0.0, 0.0, 0.0), angular=(0.0, 0.0, 0.4))
                    await asyncio.sleep(0.6)
                    assert not svc.held, svc.hold_reason
                    holder = (await op.fresh_state()).active
                    t0 = time.monotonic()
                    svc.backends[holder].block()  # commands accepted, no motion
                    while not svc.held:
                        assert time.monotonic() - t0 < 2.0, "no hold"
                        await asyncio.sleep(0.002)
                    elapsed = time.monotonic() - t0
                assert "following error" in (svc.hold_reason or "")
                assert "following error" in (svc.faults.get(holder) or "")
                # the operator resumes after unblocking: the resume is accepted and clears the fault
                svc.backends[holder].clear_faults()
                await asyncio.sleep(0.1)
                # The target restarts from the object pose of the measured joints. During a handover the
                # controller keeps its own object pose, and its approach may then report "cannot follow within
                # its joint speed limits" for a while (the controller's hold): the service's resume is the check.
                with contextlib.suppress(TimeoutError):
                    await op.resume(timeout_s=0.5)
                assert not svc.held, svc.hold_reason
                assert holder not in svc.faults
                return elapsed

        elapsed = asyncio.run(scenario())
        print(f"blocked arm → hold in {1000 * elapsed:.0f} ms")
        assert elapsed < 0.5


@pytest.mark.slow
def test_sigstop_of_the_service_for_200_ms_does_not_trip_it(tmp_path: Path) -> None:
    """The service in its own process on val3 against the controller emulators, the pipe demo moving both arms;
    the service is stopped for 200 ms five times: no following error (the emulators' arms kept moving)."""
    with EmulatedControllers(load_cell("pipe")) as emulators:
        cell = emulators.cell(feedback_timeout_s=0.3)
        cell_file = tmp_path / "pipe-val3.yaml"
        cell_file.write_text(yaml.safe_dump(cell.model_dump(mode="json")), encoding="utf-8")
        port = 18000 + os.getpid() % 1000
        cmd = [sys.executable, "-m", "server.serve_command", "--cell", str(cell_file), "--port", str(port)]
        proc = subprocess.Popen(
            [*cmd, "--no-viewer", "--token", TOKEN, "--demo", "pipe"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            cwd=Path(__file__).resolve().parents[2],
        )
        try:
            base = f"http://127.0.0.1:{port}"
            deadline = time.monotonic() + 90.0
            while True:
                assert time.monotonic() < deadline, "the service did not start"
                try:
                    if httpx.get(f"{base}/api/health", timeout=1.0).json()["cycle"] > 10:
                        break
                except httpx.HTTPError:
                    pass
                time.sleep(0.2)
            for _ in range(5):
                time.sleep(1.0)
                os.kill(proc.pid, signal.SIGSTOP)
                time.sleep(0.2)
                os.kill(proc.pid, signal.SIGCONT)
            time.sleep(1.0)
            for rid in ("R1", "R2"):
                log = httpx.get(f"{base}/api/robots/{rid}", timeout=5.0).json()["fault_log"]
                assert not [e for e in log if "following error" in e["reason"]], log
        finally:
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=30.0)
