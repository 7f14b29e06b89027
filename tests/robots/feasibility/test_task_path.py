"""Task paths: the object's pose along a turn, an orbit, a carry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from config.loader import load_cell
from robots.errors import InvalidInputError
from robots.feasibility import OrbitTask, PathTask, RotationTask, named_task
from robots.feasibility.task_path import TASK_NAMES


def _angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    c = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))


def test_a_turn_keeps_the_object_in_place_and_turns_it_right_handed_about_its_axis():
    cell = load_cell("inspection")
    task = named_task(cell, "turn+z")
    assert isinstance(task, RotationTask)
    assert task.length == pytest.approx(4 * math.pi)
    assert task.period == 2 * math.pi
    T = task.poses([0.0, 0.3, math.pi / 2])
    np.testing.assert_allclose(T[:, :3, 3], np.broadcast_to(cell.object.initial_pose.position, (3, 3)))
    assert _angle(T[0, :3, :3], T[1, :3, :3]) == pytest.approx(0.3)
    np.testing.assert_allclose(T[2, :3, :3] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)  # +x → +y
    T_minus = named_task(cell, "turn-z").poses([math.pi / 2])
    np.testing.assert_allclose(T_minus[0, :3, :3] @ [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], atol=1e-12)


def test_an_orbit_circles_the_pipe_at_the_initial_distance_fixed_or_turning():
    cell = load_cell("pipe")
    fixed, turning = named_task(cell, "orbit+"), named_task(cell, "orbit+turning")
    assert isinstance(fixed, OrbitTask)
    assert isinstance(turning, OrbitTask)
    s = np.linspace(0.0, 2 * math.pi, 9)
    for task in (fixed, turning):
        p = task.poses(s)[:, :3, 3]
        r = np.linalg.norm(p[:, 1:] - [0.0, 0.5], axis=1)  # the pipe runs along x at y = 0, z = 0.5
        np.testing.assert_allclose(r, 0.2, atol=1e-12)
        np.testing.assert_allclose(p[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(fixed.poses(s)[:, :3, :3], np.broadcast_to(np.eye(3), (9, 3, 3)), atol=1e-12)
    Rt = turning.poses([math.pi / 2])[0, :3, :3]
    assert _angle(np.eye(3), Rt) == pytest.approx(math.pi / 2)
    # both directions start the same way round: + goes from −y toward −z (right-handed about +x)
    assert fixed.poses([0.1])[0, 2, 3] < 0.5 < named_task(cell, "orbit-").poses([0.1])[0, 2, 3]


def test_a_carry_goes_toward_one_arm_across_to_the_other_and_back():
    cell = load_cell("inspection")
    task = named_task(cell, "carry")
    assert isinstance(task, PathTask)
    assert task.period is None
    assert task.length == pytest.approx(0.8)
    p = task.poses([0.0, 0.2, 0.4, 0.6, 0.8])[:, :3, 3]
    np.testing.assert_allclose(p[:, 1], [0.0, -0.2, 0.0, 0.2, 0.0], atol=1e-12)  # R1 at y = −0.6, R2 at +0.6


def test_unknown_tasks_and_progress_outside_the_task_are_clear_errors():
    cell = load_cell("inspection")
    with pytest.raises(InvalidInputError, match="unknown task"):
        named_task(cell, "spin")
    no_pipe = load_cell("inspection")
    no_pipe.obstacles = [o for o in no_pipe.obstacles if o.kind != "cylinder"]
    with pytest.raises(InvalidInputError, match="no cylinder"):
        named_task(no_pipe, "orbit+")
    with pytest.raises(InvalidInputError, match="progress"):
        named_task(cell, "turn+x").poses([-1.0])
    assert len(TASK_NAMES) == 11
