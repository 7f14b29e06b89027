"""The console's status panel shows the session recording: its file, size and dropped messages, or why it
stopped (then also as a warning)."""

from __future__ import annotations

import asyncio
from pathlib import Path

from config.loader import load_cell
from console.controls import status_markdown
from console.service_view import RuntimeServiceView
from server.recording import SessionRecorder
from server.virtual_robot_service import VirtualRobotService


def _view(recorder: SessionRecorder | None) -> RuntimeServiceView:
    service = VirtualRobotService(load_cell("inspection"), token="t", load=False, recorder=recorder)
    service.recording.start(service)
    return RuntimeServiceView(service, loop=asyncio.new_event_loop())


def test_the_status_panel_names_the_recording_and_its_dropped_messages(tmp_path: Path) -> None:
    rec = SessionRecorder(tmp_path, name="session")
    view = _view(rec)
    try:
        text = status_markdown(None, view)
        assert "recording: session.mcap" in text
        assert "0 dropped" in text
    finally:
        rec.stop()


def test_a_stopped_recording_is_a_warning(tmp_path: Path) -> None:
    (tmp_path / "f").write_text("")
    view = _view(SessionRecorder(tmp_path / "f" / "runs"))
    assert "recording: stopped: cannot record" in status_markdown(None, view)
    assert any(w.startswith("recording stopped") for w in view.status().warnings)
    assert "recording: off" in status_markdown(None, _view(None))
