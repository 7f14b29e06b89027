"""``--selection-in-thread``: the evaluator runs in a thread of the service, next to the command tick."""

from __future__ import annotations

import asyncio

import numpy as np

from config.loader import load_cell
from config.schema import Pose
from server.virtual_robot_service import VirtualRobotService


def test_the_selection_thread_has_its_own_collision_scene_and_sees_every_obstacle_move() -> None:
    """A scene query mutates its coal objects (capsule size, request, result): shared between the selection
    thread and the command tick's guard, one could measure with the other's capsule. Each has its own, and an
    obstacle moved over REST reaches both before the next evaluation."""
    svc = VirtualRobotService(load_cell("inspection"), token="t", selection_worker=False)
    core = svc.core
    assert core is not None
    assert core.selection_scene is not None
    assert core.selection_scene is not core.scene
    assert core.evaluator.scene is core.selection_scene
    assert core.controller.scene is core.scene  # the command tick's guard and planners
    moved = Pose(position=(0.85, 0.05, 0.2))
    svc.move_obstacle("camera_stand", moved)
    asyncio.run(svc._selection_tick(1.0))  # one selection cycle: obstacles applied, then the evaluation
    for scene in (core.scene, core.selection_scene):
        T = scene.obstacle("camera_stand").T_world_obstacle
        np.testing.assert_allclose(T[:3, 3], moved.position)
