"""The uvicorn server the service runs in: one configuration for ``vrobot serve``, the tests and the benchmarks.

- :func:`server_config`: what ``vrobot serve`` runs. WebSocket frames are capped at :data:`WS_MAX_SIZE_BYTES`:
  uvicorn closes the connection (code 1009) on a longer frame before it is buffered, so a client cannot make
  the service hold megabytes per message; frames up to that size reach the protocol, which answers anything
  over ``server.teleop.messages.MAX_MESSAGE_BYTES`` with a ``too_large`` error.
- No permessage-deflate on the WebSocket: a state is serialised once and the same text queued to every client
  (:mod:`server.runtime.state_publisher`), but deflate compresses it again per client, on the command loop's
  event loop (under issue 13's load, 50 observers, a fifth of the loop's WebSocket time). A state is a few
  KiB every 144 ms: the bytes saved are worth less than the loop's time.
- :func:`serve_in_thread`: the same server in a background thread on an ephemeral 127.0.0.1 port, for the
  tests, the benchmarks and the scripts that drive the real service over its sockets.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import uvicorn
from starlette.types import ASGIApp

WS_MAX_SIZE_BYTES = 65536
"""The longest WebSocket frame uvicorn accepts [bytes]; 16× the protocol's longest message."""


def server_config(
    app: ASGIApp, *, host: str, port: int, log_level: str = "info", log_config: dict[str, Any] | None = None
) -> uvicorn.Config:
    """The uvicorn configuration of the service (``app``: the ASGI app of ``server.app.create_app``);
    ``log_config``: uvicorn's logging configuration (default: its own)."""
    extra: dict[str, Any] = {} if log_config is None else {"log_config": log_config}
    return uvicorn.Config(
        app,
        host=host,
        port=port,
        log_level=log_level,
        ws_max_size=WS_MAX_SIZE_BYTES,
        ws_per_message_deflate=False,
        **extra,
    )


@contextmanager
def serve_in_thread(
    app: ASGIApp,
    *,
    ready: Callable[[], bool] = lambda: True,
    timeout_s: float = 30.0,
    log_level: str = "warning",
) -> Iterator[int]:
    """Run ``app`` with :func:`server_config` on 127.0.0.1 in a daemon thread; yield its port.

    Yields once uvicorn has started (the app's lifespan has run) and ``ready()`` is true; raises RuntimeError
    when that takes longer than ``timeout_s`` [s] or the server thread dies. On exit, the server is asked to
    stop and joined (at most 15 s)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", 0))
    port = int(sock.getsockname()[1])
    server = uvicorn.Server(server_config(app, host="127.0.0.1", port=port, log_level=log_level))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True, name="uvicorn")
    thread.start()
    deadline = time.monotonic() + timeout_s
    try:
        while not (server.started and ready()):
            if time.monotonic() > deadline or not thread.is_alive():
                raise RuntimeError("service did not start")
            time.sleep(0.01)
        yield port
    finally:
        server.should_exit = True
        thread.join(15.0)
        sock.close()
