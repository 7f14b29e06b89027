"""The real app with the service's uvicorn configuration on an ephemeral loopback port, in a background thread."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from config.schema import CellConfig
from server.app import create_app
from server.http_server import serve_in_thread
from server.recording.session_recorder import SessionRecorder

TOKEN = "test-token-123"


@contextmanager
def running_service(
    cell: CellConfig, *, demo: str | None = None, recorder: SessionRecorder | None = None
) -> Iterator[tuple[str, object]]:
    """Yield (base URL "127.0.0.1:port", the app) while the service runs (``recorder``: recorded)."""
    app = create_app(cell, token=TOKEN, demo=demo, viewer=False, recorder=recorder)
    with serve_in_thread(app, timeout_s=10.0) as port:
        yield f"127.0.0.1:{port}", app
