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


def test_an_approach_that_stops_the_object_gives_up_soon() -> None:
    """The operator of benchmarks/bench_service.py (a sway about z, ω = 0.3 sin(0.5 t) rad/s, sent every 20 ms),
    on simulated time: near 50° R1's open gripper, sliding in for a handover, is where the view's margin would
    go if the object moved on, and R1 cannot slide on either. It aborts after 0.3 s without progress instead of
    the 2 s stall timeout (the operator was held 2.1 s), and the object goes on with R2."""
    import json
    import math

    from config.loader import load_cell
    from robots.planning.planning_budget import CountingClock, use_planning_clock
    from server.simulation.simulated_session import SimulatedSession

    use_planning_clock(CountingClock())
    try:
        with SimulatedSession(load_cell("inspection")) as s:
            s.send(json.dumps({"type": "resume"}))
            held_s, next_send = 0.0, 0.0
            for k in range(int(8.0 / s.comm_period_s)):
                t = k * s.comm_period_s
                if t + 1e-9 >= next_send:
                    w = 0.3 * math.sin(0.5 * (t + 0.1))
                    s.send(json.dumps({"type": "twist", "linear": [0, 0, 0], "angular": [0, 0, w]}))
                    next_send += 0.02
                s.step()
                out = s.service.last_output
                held_s += s.comm_period_s * bool(s.service.held or getattr(out, "held", False))
    finally:
        use_planning_clock(None)
    assert held_s < 1.5
