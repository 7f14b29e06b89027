"""Issue 11's promise, on simulated time: an operator who turns the cube about the vertical at a constant
0.25 rad/s, never waiting for the arms, turns it two full turns; the pair hands it over again and again, never
holds the operator, and keeps every guarantee (benchmarks/bench_tasks.py prints the whole table)."""

from __future__ import annotations

from server.simulation.task_runner import run_task
from server.simulation.tasks import TASKS


def test_the_cube_turns_720_degrees_about_the_vertical_without_a_hold() -> None:
    result = run_task(TASKS["turn_+z"])
    assert result.done, result.end
    assert result.holds == 0, result.last_hold_reason
    assert result.transfers >= 8  # one arm holds a side face over ~100°: 720° needs a chain
    assert result.violations == 0, result.first_violations
    assert result.slowdown is not None
    assert result.slowdown <= 1.3


def test_one_arm_alone_cannot_turn_it_far() -> None:
    result = run_task(TASKS["turn_+z"], arm="R2", seconds=30.0)
    assert not result.done
    assert result.progress < 0.2  # under 144° of 720°
    assert result.violations == 0
