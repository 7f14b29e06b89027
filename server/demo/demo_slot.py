"""Which built-in demos the cell offers, and the one that plays (``vrobot serve --demo``, the console)."""

from __future__ import annotations

import asyncio
import logging

from server.demo.demo_player import DEMOS, DemoPlayer
from server.service_api import ServiceApi

logger = logging.getLogger(__name__)


def _log_demo_failure(task: asyncio.Task[None]) -> None:
    """A demo that stopped on an error says so (it has already released the operator slot: the robot holds)."""
    if not task.cancelled() and (e := task.exception()) is not None:
        logger.error("demo stopped by an error: %r", e, exc_info=e)


class DemoSlot:
    """At most one demo of ``service``'s cell at a time, playing as its operator."""

    def __init__(self, service: ServiceApi) -> None:
        self._service = service
        self._task: asyncio.Task[None] | None = None

    @property
    def names(self) -> tuple[str, ...]:
        """The built-in demos this cell can play (``pipe`` needs a cylinder obstacle named ``pipe``)."""
        has_pipe = any(o.name == "pipe" and o.kind == "cylinder" for o in self._service.cell.obstacles)
        return tuple(d for d in DEMOS if d != "pipe" or has_pipe)

    @property
    def playing(self) -> bool:
        return self._task is not None and not self._task.done()

    def start(self, name: str) -> None:
        """Play ``name`` as the operator; ValueError while an operator or another demo is on."""
        if name not in self.names:
            raise ValueError(f"unknown demo {name!r} for this cell; available: {', '.join(self.names)}")
        if self.playing:
            raise ValueError("a demo is already playing; stop it first")
        if self._service.operator is not None:
            raise ValueError("an operator is connected; the demo would take the operator's place")
        self._task = DemoPlayer.for_cell(self._service, name).start()
        self._task.add_done_callback(_log_demo_failure)

    def stop(self) -> None:
        """Stop the demo: it gives the operator slot back and the Virtual Robot holds (an operator left)."""
        if self._task is not None and not self._task.done():
            self._task.cancel()
