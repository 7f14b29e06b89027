"""The operator's window: viser 3D scene and graphs, the browser page at / (imports: robots, config, the teleop
protocol's commands)."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from console.viewer import ConsoleHandle
    from server.service_api import ServiceApi


def start_console(service: ServiceApi, *, host: str = "127.0.0.1", port: int = 8080) -> ConsoleHandle:
    """Start the console (see :func:`console.viewer.start_console`); viser is imported only when used."""
    from console.viewer import start_console as _start

    return _start(service, host=host, port=port)


__all__ = ["start_console"]
