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


def test_an_arm_that_meets_a_singularity_carries_the_object_up_to_it_not_a_horizon_before() -> None:
    """About +x neither arm can take over (the oracle: R1 alone to 87°, then σ_min falls below the guard's
    threshold). Φ falls to 0 0.72 s of motion (≈ 10°) before that; the object must still go on to the last pose
    R1 can hold, one plan step short of the oracle's limit at most (it stopped at 77° when Φ = 0 held it)."""
    result = run_task(TASKS["turn_+x"], seconds=10.0)
    reached_deg = 720.0 * result.progress
    assert 83.0 <= reached_deg <= 87.5, result.end
    assert result.violations == 0, result.first_violations
