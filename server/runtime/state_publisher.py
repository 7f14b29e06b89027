"""The state messages' fan-out to the WebSocket clients: one bounded queue per client, never a wait."""

from __future__ import annotations

import asyncio
import contextlib
import json
from typing import Any

CLIENT_QUEUE = 8
"""State messages buffered per client; a slow client loses the oldest, never stalls the loops."""


class StatePublisher:
    """Every subscribed client's queue of JSON texts."""

    def __init__(self, *, queue_len: int = CLIENT_QUEUE) -> None:
        self._queue_len = queue_len
        self._subscribers: set[asyncio.Queue[str]] = set()

    def subscribe(self) -> asyncio.Queue[str]:
        """A queue of every message published from now on; give it back with :meth:`unsubscribe`."""
        q: asyncio.Queue[str] = asyncio.Queue(maxsize=self._queue_len)
        self._subscribers.add(q)
        return q

    def unsubscribe(self, q: asyncio.Queue[str]) -> None:
        self._subscribers.discard(q)

    @property
    def client_count(self) -> int:
        return len(self._subscribers)

    def publish(self, message: dict[str, Any]) -> None:
        """Serialise once, queue to every client; a full queue drops its oldest message."""
        text = json.dumps(message)
        for q in self._subscribers:
            if q.full():
                with contextlib.suppress(asyncio.QueueEmpty):
                    q.get_nowait()
            q.put_nowait(text)
