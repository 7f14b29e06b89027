"""Approach and idle planning share the selection period's deadline (robots/planning/planning_budget.py)."""

from __future__ import annotations

import time

from robots.planning.planning_budget import MIN_PLANNING_TIME_S, remaining_budget


def test_the_budget_is_the_planners_own_without_a_deadline() -> None:
    assert remaining_budget(None, 0.15) == 0.15


def test_the_deadline_caps_the_budget_and_a_spent_one_plans_nothing() -> None:
    now = time.perf_counter()
    capped = remaining_budget(now + 0.05, 0.15)
    assert capped is not None
    assert 0.04 < capped <= 0.05
    assert remaining_budget(now + 10.0, 0.15) == 0.15
    assert remaining_budget(now + 0.5 * MIN_PLANNING_TIME_S, 0.15) is None
    assert remaining_budget(now - 1.0, 0.15) is None
