"""The evaluator in its worker process: same results as in-process, live §IV parameters, faults."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from config.loader import load_cell
from config.schema import CellConfig
from robots.collision.collision_scene import CollisionScene
from robots.geometry.se3 import pose_matrix
from robots.kinematics.arm_model import ArmModel
from robots.planning.cell_controller import CellController
from robots.selection.evaluator import Evaluator
from robots.selection.selection_result import EvaluationInput, OperatorTrajectory, RobotInput
from server.runtime.selection_worker import SelectionWorker, SelectionWorkerError


def _input(cell: CellConfig, t: float) -> EvaluationInput:
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    controller = CellController(cell, arms, CollisionScene(cell))
    holder = cell.object.initial_holder or cell.robots[0].id
    grasp = controller.committed_grasps[holder]
    T0 = pose_matrix(cell.object.initial_pose.position, cell.object.initial_pose.orientation)
    times = t - 0.144 * np.arange(8)[::-1]
    q0 = np.asarray(cell.object.initial_pose.orientation)
    traj = OperatorTrajectory(times, np.tile(T0[:3, 3], (8, 1)), np.tile(q0, (8, 1)))
    robots = tuple(
        RobotInput(r.id, controller.initial_q[r.id], r.id == holder, grasp if r.id == holder else None)
        for r in cell.robots
    )
    return EvaluationInput(t, robots, traj, holder, T0, frozenset({grasp}))


@pytest.fixture(scope="module")
def cell() -> CellConfig:
    return load_cell("inspection")


def test_worker_equals_in_process_and_takes_live_selection_parameters(cell: CellConfig) -> None:
    worker = SelectionWorker(cell, timeout_s=30.0)
    worker.start()
    try:
        inp = _input(cell, 10.0)
        remote = asyncio.run(worker.evaluate(inp))
        arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
        local = Evaluator(cell, arms, CollisionScene(cell)).evaluate(inp)
        assert remote.selected == local.selected
        for rid, ev in local.robots.items():
            assert remote.robots[rid].Reval == pytest.approx(ev.Reval, abs=1e-12)
            assert remote.robots[rid].grasp == ev.grasp

        # the console changes the A/B map on the service's (live) config: the worker's evaluator follows
        live = cell.method.selection.model_copy(update={"a_max": 0.35, "a_min": 0.35})
        worker.set_selection_config(live)
        assert pytest.approx(0.35) == asyncio.run(worker.evaluate(_input(cell, 10.144))).A
    finally:
        worker.stop()


def test_a_dead_worker_is_reported_not_waited_for(cell: CellConfig) -> None:
    worker = SelectionWorker(cell, timeout_s=30.0)
    worker.start()
    worker.kill()
    with pytest.raises(SelectionWorkerError):
        asyncio.run(worker.evaluate(_input(cell, 1.0)))
