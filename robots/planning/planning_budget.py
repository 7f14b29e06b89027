"""The planning time left in a selection cycle (§G): approach and idle paths share one deadline.

The selection worker answers every T_s = 144 ms with the evaluation (Eqs. 1–13) and, after it, the paths the
controller will follow. Each planner has its own budget per call (``max_time_s``); within a cycle they also
share a deadline, so that evaluation plus planning never overrun the period: a planner gets
``min(its budget, deadline − now)``, and nothing when less than ``MIN_PLANNING_TIME_S`` is left (the
controller then keeps its guarded straight line, and the next cycle plans again).
"""

from __future__ import annotations

import time
from collections.abc import Callable

MIN_PLANNING_TIME_S = 0.005
"""Less time than this left before the deadline: do not start a search [s]."""

_clock: Callable[[], float] = time.perf_counter


def planning_clock() -> float:
    """The planners' clock [s]: ``time.perf_counter`` unless :func:`use_planning_clock` replaced it."""
    return _clock()


def use_planning_clock(clock: Callable[[], float] | None) -> None:
    """Read ``clock`` instead of ``time.perf_counter`` for every planning budget and deadline (None: back to
    ``time.perf_counter``). A session on simulated time (``vrobot replay``) passes a :class:`CountingClock`:
    a budget is then a number of planner iterations, the same on any host, and a replay is deterministic."""
    global _clock
    _clock = time.perf_counter if clock is None else clock


class CountingClock:
    """A deterministic stand-in for wall time: every reading advances it by ``step_s`` [s].

    The planners read their clock once per RRT-Connect iteration and once per shortcut round, so with
    ``step_s`` about one iteration's cost a budget of ``max_time_s`` buys ``max_time_s / step_s`` iterations."""

    def __init__(self, step_s: float = 0.001) -> None:
        self.step_s = float(step_s)
        self.now_s = 0.0

    def __call__(self) -> float:
        self.now_s += self.step_s
        return self.now_s


def deadline_in(seconds: float) -> float:
    """The deadline ``seconds`` [s] from now, on the clock :func:`remaining_budget` reads."""
    return planning_clock() + seconds


def remaining_budget(deadline_s: float | None, max_time_s: float) -> float | None:
    """This call's planning budget [s]: ``max_time_s`` capped by ``deadline_s`` (a :func:`planning_clock`
    value; None: no deadline), or None when less than ``MIN_PLANNING_TIME_S`` is left."""
    if deadline_s is None:
        return max_time_s
    left = deadline_s - planning_clock()
    if left < MIN_PLANNING_TIME_S:
        return None
    return min(max_time_s, left)


__all__ = [
    "MIN_PLANNING_TIME_S",
    "CountingClock",
    "deadline_in",
    "planning_clock",
    "remaining_budget",
    "use_planning_clock",
]
