"""A periodic timer on absolute deadlines: tick k is due at start + k·period, so lateness never accumulates.

Each wait returns how late the wake-up was (jitter [s]); ticks whose deadline passed entirely while the
previous tick ran are counted as missed and skipped (the phase is kept).
"""

from __future__ import annotations

import asyncio
import math
import time
from collections import deque


class DeadlineTimer:
    """``await timer.wait()`` once per cycle; see the module docstring."""

    def __init__(self, period_s: float, *, history: int = 4096) -> None:
        if period_s <= 0.0:
            raise ValueError("period_s must be positive")
        self.period_s = period_s
        self._next_s: float | None = None
        self.missed = 0
        """Deadlines that passed without a tick (the previous tick overran) [count]."""
        self.ticks = 0
        self.lateness_s: deque[float] = deque(maxlen=history)
        """Wake-up minus deadline of recent ticks [s]."""
        self.slept = False
        """The last :meth:`wait` slept: the loop's other tasks had a turn before this tick (False for a tick
        run straight after an overrun one)."""

    async def wait(self) -> float:
        """Sleep until the next deadline; return the scheduled time of this tick (monotonic [s])."""
        now = time.monotonic()
        if self._next_s is None:
            self._next_s = now
        elif now > self._next_s + self.period_s:
            skipped = math.floor((now - self._next_s) / self.period_s)
            self.missed += skipped
            self._next_s += skipped * self.period_s
        # always yield, even when the deadline has passed: after a stall the other tasks (the backends' feedback
        # readers, the WebSocket handlers) must run before the next tick, or back-to-back ticks see stale data
        self.slept = True  # this wait yielded to the loop (always: see above), so the other tasks had a turn
        await asyncio.sleep(max(0.0, self._next_s - now))
        due = self._next_s
        self.lateness_s.append(max(0.0, time.monotonic() - due))
        self.ticks += 1
        self._next_s = due + self.period_s
        return due
