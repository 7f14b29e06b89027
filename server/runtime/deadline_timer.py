"""A periodic timer on absolute deadlines: tick k is due at start + k·period, so lateness never accumulates.

Each wait returns how late the wake-up was (jitter [s]); ticks whose deadline passed entirely while the
previous tick ran are counted as missed and skipped (the phase is kept).

asyncio wakes a sleeping task through ``epoll_wait``, whose timeout is whole milliseconds rounded up: a plain
``asyncio.sleep`` to a deadline wakes 1–2 ms late (median 1.2 ms, p90 2.1 ms measured on an idle host with
``python -m benchmarks.bench_host_floor``), which alone is issue #4's whole jitter budget. With ``precise_tail_s``
the timer sleeps on the loop until that long before the deadline and then sleeps the remaining sub-millisecond
with ``time.sleep`` (``clock_nanosleep``: microsecond wake-ups, the CPU is free meanwhile) in 0.2 ms slices, the
loop's ready I/O (an operator message) handled between them, so the tick starts at its deadline, never before it
(median 0.1 ms late, p90 0.2 ms on the same host). Only the command loop's timer uses it: a second timer with a
tail would sleep inside the first one's.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections import deque

PRECISE_TAIL_S = 0.0015
"""The blocking tail for a timer that must start on time: epoll's 1 ms rounding plus 0.5 ms for the loop's other
ready callbacks of that iteration [s]."""

TAIL_SLICE_S = 0.0002
"""The tail sleeps in slices this long, with a turn of the loop between them [s]."""


class DeadlineTimer:
    """``await timer.wait()`` once per cycle; see the module docstring."""

    def __init__(self, period_s: float, *, history: int = 4096, precise_tail_s: float = 0.0) -> None:
        if period_s <= 0.0:
            raise ValueError("period_s must be positive")
        if not 0.0 <= precise_tail_s < period_s:
            raise ValueError("precise_tail_s must be in [0, period_s)")
        self.period_s = period_s
        self.precise_tail_s = precise_tail_s
        """How long before each deadline the loop's sleep ends and a blocking precise sleep takes over [s]."""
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
        due = self._next_s
        await asyncio.sleep(max(0.0, due - now - self.precise_tail_s))
        if self.precise_tail_s > 0.0:
            # the tail in slices, the loop's ready I/O run between them: an operator message that arrives
            # now is read before this tick, not after it (it would wait a whole period); never early
            while (tail := due - time.monotonic()) > 0.0:
                time.sleep(min(tail, TAIL_SLICE_S))
                if due - time.monotonic() > 0.0:
                    await asyncio.sleep(0)
        self.lateness_s.append(max(0.0, time.monotonic() - due))
        self.ticks += 1
        self._next_s = due + self.period_s
        return due
