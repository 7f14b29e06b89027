"""The operator's window: viser 3D scene and graphs, the browser page at / (imports: robots, config)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from console.viewer import ConsoleHandle


def start_console(service: Any, *, host: str = "127.0.0.1", port: int = 8080) -> ConsoleHandle:
    """Start the console (see :func:`console.viewer.start_console`); viser is imported only when used."""
    from console.viewer import start_console as _start

    return _start(service, host=host, port=port)


__all__ = ["start_console"]
