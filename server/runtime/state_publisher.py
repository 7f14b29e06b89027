"""The state messages' fan-out to the WebSocket clients: one bounded queue per client, never a wait.

Each message is serialised once, and every client's queue holds that same text; ``GET /api/state`` answers
with it too (:meth:`StatePublisher.last_text_of`), so neither 50 observers nor 20 REST clients polling at 10 Hz
serialise or validate a state on the command loop's event loop (issue 13's load)."""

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
        self._last: tuple[dict[str, Any], str] | None = None
        """The last message published and its JSON text."""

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

    def last_text_of(self, message: dict[str, Any] | None) -> str | None:
        """The JSON text ``message`` was published as, when it is the last message published (the same
        object); else None (never published, or changed hands since: serialise it yourself)."""
        if message is None or self._last is None or self._last[0] is not message:
            return None
        return self._last[1]

    def publish(self, message: dict[str, Any]) -> None:
        """Serialise once, queue to every client; a full queue drops its oldest message. ``message`` must
        not be changed afterwards (its text is kept for :meth:`last_text_of`)."""
        text = json.dumps(message)
        self._last = (message, text)
        for q in self._subscribers:
            if q.full():
                with contextlib.suppress(asyncio.QueueEmpty):
                    q.get_nowait()
            q.put_nowait(text)
