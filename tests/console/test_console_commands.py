"""The console's operator commands are the teleop protocol's and take the operator's one path
(``handle_command``): refused while held like a WebSocket operator's, and recorded with the source "console"."""

from __future__ import annotations

import asyncio

import pytest

from config.loader import load_cell
from console.service_view import ConsoleCommand, ConsoleCommandError, RuntimeServiceView
from server.teleop.messages import HoldCommand, OperatorCommand, PoseCommand
from server.virtual_robot_service import VirtualRobotService


class _Spy(VirtualRobotService):
    def __init__(self) -> None:
        super().__init__(load_cell("inspection"), token="t", load=False)
        self.seen: list[tuple[OperatorCommand, str]] = []

    def handle_command(self, msg: OperatorCommand, *, raw: str | None = None, source: str = "demo") -> None:
        self.seen.append((msg, source))
        super().handle_command(msg, raw=raw, source=source)


def _apply(view: RuntimeServiceView, loop: asyncio.AbstractEventLoop, command: ConsoleCommand) -> None:
    future = view.submit(command)
    loop.run_until_complete(asyncio.sleep(0))  # the loop runs the call_soon_threadsafe callback
    future.result(timeout=1.0)


def test_a_console_hold_and_pose_go_through_handle_command() -> None:
    loop = asyncio.new_event_loop()
    try:
        service = _Spy()  # no core: the service runs held
        view = RuntimeServiceView(service, loop=loop)
        pose = PoseCommand(type="pose", position=(0.5, 0.0, 0.3), orientation=(1.0, 0.0, 0.0, 0.0))
        with pytest.raises(ConsoleCommandError, match="held"):
            _apply(view, loop, pose)
        _apply(view, loop, HoldCommand(type="hold"))
        assert [(type(m).__name__, s) for m, s in service.seen] == [
            ("PoseCommand", "console"),
            ("HoldCommand", "console"),
        ]
    finally:
        loop.close()


def test_a_console_hold_keeps_its_reason() -> None:
    service = VirtualRobotService(load_cell("inspection"), token="t", load=False)
    service.hold_latch.release()  # as if the core had loaded: nothing latched
    service.handle_command(HoldCommand(type="hold"), source="console")
    assert service.hold_reason == "hold from the console"
    service.hold_latch.release()
    service.handle_command(HoldCommand(type="hold"), source="websocket")
    assert service.hold_reason == "operator hold"
