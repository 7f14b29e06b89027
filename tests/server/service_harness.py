"""Run the real app with uvicorn on an ephemeral loopback port in a background thread."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import uvicorn

from config.schema import CellConfig
from server.app import create_app

TOKEN = "test-token-123"


@contextmanager
def running_service(cell: CellConfig, *, demo: str | None = None) -> Iterator[tuple[str, object]]:
    """Yield (base URL "127.0.0.1:port", the app) while the service runs."""
    app = create_app(cell, token=TOKEN, demo=demo, viewer=False)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", ws_max_size=65536))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10.0
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("service did not start")
        time.sleep(0.01)
    try:
        yield f"127.0.0.1:{port}", app
    finally:
        server.should_exit = True
        thread.join(10.0)
        sock.close()
