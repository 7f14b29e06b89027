"""The planning time left in a selection cycle (§G): approach and idle paths share one deadline.

The selection worker answers every T_s = 144 ms with the evaluation (Eqs. 1–13) and, after it, the paths the
controller will follow. Each planner has its own budget per call (``max_time_s``); within a cycle they also
share a deadline, so that evaluation plus planning never overrun the period: a planner gets
``min(its budget, deadline − now)``, and nothing when less than ``MIN_PLANNING_TIME_S`` is left (the
controller then keeps its guarded straight line, and the next cycle plans again).
"""

from __future__ import annotations

import time

MIN_PLANNING_TIME_S = 0.005
"""Less time than this left before the deadline: do not start a search [s]."""


def deadline_in(seconds: float) -> float:
    """The deadline ``seconds`` [s] from now, on the clock :func:`remaining_budget` reads."""
    return time.perf_counter() + seconds


def remaining_budget(deadline_s: float | None, max_time_s: float) -> float | None:
    """This call's planning budget [s]: ``max_time_s`` capped by ``deadline_s`` (a ``time.perf_counter()``
    value; None: no deadline), or None when less than ``MIN_PLANNING_TIME_S`` is left."""
    if deadline_s is None:
        return max_time_s
    left = deadline_s - time.perf_counter()
    if left < MIN_PLANNING_TIME_S:
        return None
    return min(max_time_s, left)


__all__ = ["MIN_PLANNING_TIME_S", "deadline_in", "remaining_budget"]
