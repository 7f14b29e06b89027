"""The service's feedback-silence rule: a real silence faults the arm; a stall of the service's own loop does not.

The backends' readers run on the service's event loop. After the loop itself stalls (a loaded host), the
command timer runs a late tick and then a catch-up tick back to back, before any reader had a turn: both see
old feedback, yet nothing was silent while the service was awake to hear it.
"""

from __future__ import annotations

import asyncio
import time

import pytest

from config.loader import load_cell
from server.backends.sim_backend import SimBackend
from server.runtime.deadline_timer import DeadlineTimer
from server.virtual_robot_service import VirtualRobotService

T_C = 0.018


@pytest.fixture
def service() -> VirtualRobotService:
    return VirtualRobotService(load_cell("inspection"), token="t", selection_worker=False)


def _publish_all(svc: VirtualRobotService, now: float) -> None:
    for b in svc.backends.values():
        assert isinstance(b, SimBackend)
        b._publish(now)


def test_a_late_tick_and_its_catch_up_ticks_do_not_fault(service: VirtualRobotService) -> None:
    t = 100.0
    for _ in range(5):  # steady ticks, fresh feedback
        t += T_C
        _publish_all(service, t)
        service._check_backends(t)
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


async def _timer_ticks(timer: DeadlineTimer, n: int, *, stall_s: float) -> list[bool]:
    slept = []
    for k in range(n):
        await timer.wait()
        slept.append(timer.slept)
        if k == 1:
            time.sleep(stall_s)  # the tick overruns: the loop is blocked
    return slept


def test_the_timer_says_which_ticks_ran_without_sleeping() -> None:
    slept = asyncio.run(_timer_ticks(DeadlineTimer(0.01), 6, stall_s=0.035))
    assert slept[2] is False  # straight after the overrun
    assert slept[-1] is True  # back on its deadlines


def test_a_silence_on_time_faults_the_arm_and_holds(service: VirtualRobotService) -> None:
    t = 100.0
    for _ in range(5):
        t += T_C
        _publish_all(service, t)
        service._check_backends(t)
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
    t = 100.0
    for _ in range(5):
        t += T_C
        _publish_all(service, t)
        service._check_backends(t)
    last = t
    n = 0
    while "R1" not in service.faults:
        t += T_C
        n += 1
        service._check_backends(t)
        assert n < 10
    stale_s = max(3.0 * T_C, 0.05)
    assert t - last <= stale_s + 2 * T_C + 1e-9
