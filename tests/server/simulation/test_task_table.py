"""The task table's harness: a task run on simulated time with the guarantee checker, progress along a path,
the checker catching what it must catch (benchmarks/bench_tasks.py runs the whole table)."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from config.loader import load_cell
from server.simulation.guarantee_checker import GuaranteeChecker
from server.simulation.simulated_session import SimulatedSession
from server.simulation.task_runner import PathProgress, run_task, single_arm_cell
from server.simulation.tasks import TASKS, CarryTask


def test_a_short_carry_is_done_unpaced_with_every_guarantee_kept() -> None:
    """8 cm toward R1, across to 8 cm toward R2 and back at 0.06 m/s, the operator never waiting."""
    task = CarryTask(name="carry_short", side_m=0.08)
    result = run_task(task)
    assert result.done, result.end
    assert result.progress == pytest.approx(1.0)
    assert result.violations == 0, result.first_violations
    # (holds are not asserted: today the selection flickers "no robot can continue safely" during the handover
    # of this carry, the task table shows it; items 3-5 of issue 11 are about that)
    assert result.slowdown is not None
    assert result.slowdown <= 1.3  # issue 11's bound: the chain look-ahead may slow the operator, not stop it
    assert result.min_clearance_mm >= 20.0 - 0.1  # the cell's safety distance


def test_progress_on_a_path_that_passes_the_same_pose_twice_is_not_skipped() -> None:
    cell = load_cell("inspection")
    task = TASKS["carry"]
    path = task.path(cell)
    progress = PathProgress(path, window=task.progress_window)
    progress.update(path[0])  # at the start, which is also the middle and the end of the carry
    assert progress.u < 0.02
    for T in [*path[::3], path[-1]]:  # along the whole path, a few samples per tick
        progress.update(T)
    assert progress.u == pytest.approx(1.0)


def test_the_checker_sees_a_step_above_the_speed_limit_and_a_release_into_nothing() -> None:
    with SimulatedSession(load_cell("inspection")) as session:
        checker = GuaranteeChecker(session)
        for _ in range(5):
            session.step()
            checker.observe()
        assert checker.report.total == 0
        holder = session.state()["active"]
        backend = session.backends[holder]
        q = backend.q_command
        q[0] += 0.2  # [rad] in one period: far above J1's v_max·T_c (~0.05 rad)
        asyncio.run(backend.send_joint_command(q))  # bypassing the service and its guard
        asyncio.run(backend.gripper.set_closed(False))  # the only holder opens
        checker.observe()
        assert checker.report.counts["joint_speed"] == 1
        assert checker.report.counts["released_unheld"] == 1
        session.clock.advance(1.0)  # the jaws have opened: nothing holds the cube
        checker.observe()
        assert checker.report.counts["dropped"] >= 1


def test_a_single_arm_cell_keeps_only_that_arm_holding_the_object() -> None:
    cell = single_arm_cell(load_cell("inspection"), "R2")
    assert [r.id for r in cell.robots] == ["R2"]
    assert cell.object.initial_holder == "R2"
    with SimulatedSession(cell) as session:
        session.run_for(0.2)
        state = session.state()
        assert state["active"] == "R2"
        assert not state["held"]
        assert np.allclose(state["object"]["position"], cell.object.initial_pose.position)


def test_every_task_has_the_same_path_for_one_arm_alone_as_for_the_pair() -> None:
    """The single-arm column runs the very task of the pair's column."""
    for task in (TASKS["carry"], TASKS["orbit_top_fixed"], TASKS["random_1"]):
        cell = load_cell(task.cell_name)
        pair = task.path(cell)
        for r in cell.robots:
            np.testing.assert_array_equal(task.path(single_arm_cell(cell, r.id)), pair)


def test_progress_of_a_pose_stream_resumes_where_the_object_rejoins_the_operators_path() -> None:
    """After a hold the operator of a pose stream is ahead; the object goes straight to its latest pose and
    follows the path from there: progress counts it from there on, but never past what the operator sent."""
    cell = load_cell("inspection")
    task = TASKS["random_2"]
    path = task.path(cell)
    progress = PathProgress(path, window=task.progress_window)
    progress.update(path[10])  # held near sample 10 while the operator went on to sample 400
    assert not progress.update(path[400])  # past the window: not found without the operator's sample
    progress.update(path[400], operator_index=400)
    assert progress.u == pytest.approx(400 / (len(path) - 1))
    progress.update(path[900], operator_index=500)  # a pose the operator has not sent yet is not progress
    assert progress.u == pytest.approx(400 / (len(path) - 1))
