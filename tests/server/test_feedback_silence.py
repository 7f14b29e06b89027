"""The service's feedback-silence rule: a real silence faults the arm; a stall of the service's own loop does not.

The backends' readers run on the service's event loop. After the loop itself stalls (a loaded host), every
stream looks old at the first tick, yet nothing was silent while the service was awake to hear it. The timer
yields before every tick, so the readers run before the next one; a tick that did not follow a turn of the
readers (``readers_had_turn=False``) is never taken as evidence of silence either.
"""

from __future__ import annotations

import asyncio
import time

import pytest

from config.loader import load_cell
from server.backends.sim_backend import SimBackend
from server.runtime.deadline_timer import DeadlineTimer
from server.virtual_robot_service import FEEDBACK_SILENCE_S, VirtualRobotService

T_C = 0.018


@pytest.fixture
def service() -> VirtualRobotService:
    return VirtualRobotService(load_cell("inspection"), token="t", selection_worker=False)


def _publish_all(svc: VirtualRobotService, now: float) -> None:
    for b in svc.backends.values():
        assert isinstance(b, SimBackend)
        b._publish(now)


def _steady_ticks(svc: VirtualRobotService, t: float = 100.0, n: int = 5) -> float:
    """``n`` on-time checks with fresh feedback from every arm; returns the time of the last [s]."""
    for _ in range(n):
        t += T_C
        _publish_all(svc, t)
        svc._check_backends(t)
    return t


def test_a_late_tick_and_its_catch_up_ticks_do_not_fault(service: VirtualRobotService) -> None:
    t = _steady_ticks(service)
    # the loop stalls 80 ms; the late tick and three catch-up ticks run back to back, before any reader runs
    t += 0.080
    service._check_backends(t, readers_had_turn=False)
    for _ in range(3):
        t += 0.005
        service._check_backends(t, readers_had_turn=False)
    assert service.faults == {}
    assert not service.held
    # the readers have their turn before the next (on-time) tick
    t += T_C
    _publish_all(service, t)
    service._check_backends(t)
    assert service.faults == {}
    assert not service.held


def test_the_timer_yields_before_every_tick_even_after_an_overrun() -> None:
    """The readers get their turn before each tick (tests/server/test_deadline_timer.py shows the order)."""

    async def ticks() -> list[bool]:
        timer = DeadlineTimer(0.01)
        slept = []
        for k in range(6):
            await timer.wait()
            slept.append(timer.slept)
            if k == 1:
                time.sleep(0.035)  # the tick overruns: the loop is blocked
        return slept

    assert all(asyncio.run(ticks()))


def test_a_silence_on_time_faults_the_arm_and_holds(service: VirtualRobotService) -> None:
    t = _steady_ticks(service)
    r2 = service.backends["R2"]
    assert isinstance(r2, SimBackend)
    # R1 keeps reporting, R2 goes silent; the service ticks on time
    r1 = service.backends["R1"]
    assert isinstance(r1, SimBackend)
    for _ in range(8):
        t += T_C
        r1._publish(t)
        service._check_backends(t)
    assert "R2" in service.faults
    assert service.faults["R2"].startswith("no feedback")
    assert "R1" not in service.faults
    assert service.held
    assert (service.hold_reason or "").startswith("R2 no feedback")


def test_a_silence_is_faulted_within_about_five_ticks(service: VirtualRobotService) -> None:
    """The rule is not loosened: a silence on on-time ticks is faulted ~2 ticks after the staleness limit."""
    t = _steady_ticks(service)
    last = t
    n = 0
    while "R1" not in service.faults:
        t += T_C
        n += 1
        service._check_backends(t)
        assert n < 10
    stale_s = max(3.0 * T_C, FEEDBACK_SILENCE_S)
    assert t - last <= stale_s + 2 * T_C + 1e-9
