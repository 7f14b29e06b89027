"""The demo player resumes a hold for a feedback silence that is over, and no other hold."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import server.demo.demo_player as demo_module
from config.loader import load_cell
from server.demo.demo_player import DemoPlayer
from server.teleop.messages import ErrorCode, ProtocolError
from server.virtual_robot_service import VirtualRobotService


@pytest.fixture(scope="module")
def service() -> VirtualRobotService:
    return VirtualRobotService(load_cell("inspection"), token="t", selection_worker=False)


def _player(svc: VirtualRobotService) -> DemoPlayer:
    svc.hold_latch.release()
    svc.faults.clear()
    return DemoPlayer.for_cell(svc, "inspection")


def test_a_cleared_feedback_silence_is_resumed_after_the_delay(service: VirtualRobotService) -> None:
    player = _player(service)
    service.hold("R1 no feedback for 66 ms")
    assert not player._resume_cleared_hold(0.5 * demo_module.RESUME_AFTER_S)
    assert service.held
    assert player._resume_cleared_hold(demo_module.RESUME_AFTER_S)
    assert not service.held


def test_a_silence_still_present_is_not_resumed(service: VirtualRobotService) -> None:
    player = _player(service)
    service.faults["R1"] = "no feedback for 300 ms"
    service.hold("R1 no feedback for 300 ms")
    assert not player._resume_cleared_hold(10.0)
    assert service.held
    assert service.hold_reason == "R1 no feedback for 300 ms"


@pytest.mark.parametrize(
    "reason", ["operator hold", "operator disconnected", "internal error in the command loop"]
)
def test_other_holds_are_left_to_a_human(service: VirtualRobotService, reason: str) -> None:
    player = _player(service)
    service.hold(reason)
    assert not player._resume_cleared_hold(10.0)
    assert service.hold_reason == reason


def test_a_resume_the_service_refuses_changes_nothing(
    service: VirtualRobotService, monkeypatch: pytest.MonkeyPatch
) -> None:
    player = _player(service)
    service.hold("R2 no feedback for 70 ms")

    def refuse() -> None:
        raise ProtocolError(ErrorCode.CANNOT_RESUME, "not now")

    monkeypatch.setattr(service, "resume", refuse)
    assert not player._resume_cleared_hold(10.0)
    assert service.hold_reason == "R2 no feedback for 70 ms"


def _play(svc: VirtualRobotService, *, duration_s: float) -> None:
    """Play the inspection demo for ``duration_s`` of demo time (no service loops: each twist integrates the
    previous one into the operator target, as the command loop would)."""
    import asyncio

    player = _player(svc)
    player.duration_s = duration_s
    player.done = None  # ended by its clock, not after its two turns
    asyncio.run(player.run())


def test_the_demo_clock_runs_only_while_its_twists_move_the_target(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.setattr(demo_module, "MAX_WAIT_S", 0.3)
    service = VirtualRobotService(load_cell("inspection"), token="t", selection_worker=False)
    with caplog.at_level("INFO", logger="server.demo.demo_player"):
        _play(service, duration_s=0.1)
    assert "finished" in caplog.text
    caplog.clear()
    service = VirtualRobotService(load_cell("inspection"), token="t", selection_worker=False)
    service.target._reachable = lambda _T: False  # every move stops at the edge of the workspace
    with caplog.at_level("INFO", logger="server.demo.demo_player"):
        _play(service, duration_s=0.1)
    assert "gave up" in caplog.text
    assert "edge of the workspace" in caplog.text
    assert "finished" not in caplog.text
    assert service.hold_reason is not None
    assert "gave up" in service.hold_reason, "the state says how it ended"


def test_short_waits_along_the_way_do_not_add_up_to_giving_up(monkeypatch: pytest.MonkeyPatch) -> None:
    """A loaded host makes the object lag now and then; only a wait of MAX_WAIT_S in a row gives up."""
    monkeypatch.setattr(demo_module, "MAX_WAIT_S", 0.1)
    service = VirtualRobotService(load_cell("inspection"), token="t", selection_worker=False)
    reachable = service.target._reachable
    handle_command = service.handle_command
    periods = [0]

    def counted(msg: Any) -> None:  # the player sends one command per period
        periods[0] += 1
        handle_command(msg)

    def now_and_then(T: np.ndarray) -> bool:  # every move refused, except in one period of three
        return periods[0] % 3 == 0 and reachable(T)

    service.handle_command = counted  # type: ignore[method-assign]
    service.target._reachable = now_and_then
    _play(service, duration_s=0.1)
    assert service.hold_reason is not None
    assert "finished" in service.hold_reason, service.hold_reason
    waited = float(service.hold_reason.split("motion, ")[1].split(" s waiting")[0])
    assert waited > 0.1, "the waits add up to more than MAX_WAIT_S, yet the demo finished"


def test_the_pipe_demo_ends_after_two_turns_of_the_target_about_the_pipe() -> None:
    """Not after a clock: a turn is counted from the target's angle about the pipe's axis (x here)."""
    svc = VirtualRobotService(load_cell("pipe"), token="t", selection_worker=False)
    centre = np.asarray(next(o for o in svc.cell.obstacles if o.name == "pipe").pose.position)
    p0 = svc.target.position - centre
    radius = float(np.hypot(p0[1], p0[2]))
    a0 = math.atan2(p0[2], p0[1])
    done = demo_module.OrbitAngle(svc, turns=2.0)

    def go_to(angle: float) -> bool:
        svc.target._position = centre + np.array([p0[0], radius * math.cos(angle), radius * math.sin(angle)])
        return done()

    steps = np.linspace(0.0, -4.0 * math.pi, 145)[1:]  # over the top first: decreasing angle about +x
    ended = [go_to(a0 + a) for a in steps]
    assert not any(ended), "two turns are not done before the overshoot"
    assert not go_to(a0 - 4.0 * math.pi + 0.3)  # a step back is not progress
    assert go_to(a0 - 4.0 * math.pi - 1.1 * demo_module.ORBIT_OVERSHOOT_RAD)


def test_the_inspection_demo_turns_on_without_turning_back_and_ends_after_two_turns() -> None:
    """Unpaced: the same +z twist every period, whatever the arms do; done by the target's angle about z."""
    svc = VirtualRobotService(load_cell("inspection"), token="t", selection_worker=False)
    player = DemoPlayer.for_cell(svc, "inspection")
    assert not player.paced
    sent: list[Any] = []
    svc.handle_command = sent.append  # type: ignore[method-assign]
    svc.last_output = type("Held", (), {"held": True})()  # the arms hold the object still: no pacing on it
    for _ in range(20):
        assert player.play_period()
    assert {tuple(m.angular) for m in sent} == {(0.0, 0.0, demo_module.INSPECTION_TURN_RATE)}
    done = demo_module.TurnAngle(svc, np.array([0.0, 0.0, 1.0]))
    for k in range(1, 90):  # 8° steps: 712° is not two turns, 720° is
        svc.target._orientation = np.array(
            [math.cos(math.radians(4 * k)), 0.0, 0.0, math.sin(math.radians(4 * k))]
        )
        assert not done()
    svc.target._orientation = np.array([1.0, 0.0, 0.0, 0.0])
    assert done()
