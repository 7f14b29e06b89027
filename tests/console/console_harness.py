"""The real service (uvicorn on an ephemeral loopback port) with the operator page and the 3D console."""

from __future__ import annotations

import asyncio
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from config.schema import CellConfig
from console.page_routes import router as page_router
from console.viewer import ConsoleHandle, start_console
from server.app import create_app
from server.http_server import serve_in_thread

TOKEN = "console-test-token"


@dataclass
class RunningService:
    base_url: str
    """http://127.0.0.1:port"""
    app: Any
    service: Any
    console: ConsoleHandle | None
    loop: asyncio.AbstractEventLoop

    def call(self, fn: Any, *args: Any) -> Any:
        """Run ``fn(*args)`` on the service's loop and return its result (the service is not thread-safe)."""

        async def run() -> Any:
            return fn(*args)

        return asyncio.run_coroutine_threadsafe(run(), self.loop).result(5.0)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def running_service(cell: CellConfig, *, with_console: bool = True) -> Iterator[RunningService]:
    app = create_app(cell, token=TOKEN, viewer=False)
    app.include_router(page_router)
    service = app.state.service
    with serve_in_thread(app, ready=lambda: bool(service._tasks), timeout_s=15.0) as port:
        yield from _with_console(app, service, port, with_console=with_console)


def _with_console(app: Any, service: Any, port: int, *, with_console: bool) -> Iterator[RunningService]:
    loop = service._tasks[0].get_loop()
    handle: ConsoleHandle | None = None
    if with_console:

        async def start() -> ConsoleHandle:
            return start_console(service, host="127.0.0.1", port=_free_port())

        handle = asyncio.run_coroutine_threadsafe(start(), loop).result(30.0)
        app.state.console = handle
    try:
        yield RunningService(f"http://127.0.0.1:{port}", app, service, handle, loop)
    finally:
        if handle is not None:
            handle.stop()
