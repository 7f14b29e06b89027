"""``exclude_links_from_los_rows``: closed-jaw and open-jaw configurations in one scene query give the same
numbers as one query each (the selection cycle's open-approach rows share the distances' query)."""

from __future__ import annotations

import numpy as np
import pytest

from config.loader import load_cell
from robots.collision.collision_scene import CollisionScene
from robots.collision.errors import ShapeMismatchError
from robots.geometry.se3 import pose_inverse
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps


def test_per_row_line_of_sight_exclusion_equals_separate_queries() -> None:
    cell = load_cell("inspection")
    scene = CollisionScene(cell)
    arm = ArmModel(cell.robots[0], cell.gripper)
    fingers = [i for i, c in enumerate(arm.capsules) if c.name.startswith("gripper_finger")]
    T = np.eye(4)
    T[:3, 3] = (0.0, 0.0, 0.45)
    # arms holding the cube (fingers next to the line of sight's end) and random configurations
    T_tool_object = pose_inverse(object_grasps(cell.object))
    held = np.concatenate([arm.ik(T, T_tool_object[g], np.array(cell.robots[0].home_q)).q for g in range(6)])
    held = held[np.isfinite(held).all(axis=1)]
    Q = np.concatenate([held, np.random.default_rng(5).uniform(arm.q_lower, arm.q_upper, size=(20, 6))])
    S, r = arm.capsule_segments(Q, jaw_width=cell.object.size), arm.capsule_radii
    rows = np.arange(Q.shape[0]) % 2 == 0  # every other configuration excludes its fingers from the line of sight
    both = scene.link_distances(
        S, r, T_world_object=T, exclude_links_from_los=fingers, exclude_links_from_los_rows=rows
    )
    excl = scene.link_distances(S, r, T_world_object=T, exclude_links_from_los=fingers)
    full = scene.link_distances(S, r, T_world_object=T)
    np.testing.assert_array_equal(both.distance[rows], excl.distance[rows])
    np.testing.assert_array_equal(both.distance[~rows], full.distance[~rows])
    np.testing.assert_array_equal(both.nearest[rows], excl.nearest[rows])
    np.testing.assert_array_equal(both.nearest[~rows], full.nearest[~rows])
    # the exclusion is visible on both kinds of rows: a holding finger is nearest to the line of sight
    differs = (excl.distance != full.distance).any(axis=1)
    assert differs[rows].any()
    assert differs[~rows].any()


def test_per_row_exclusion_of_the_wrong_shape_is_refused() -> None:
    cell = load_cell("inspection")
    scene = CollisionScene(cell)
    arm = ArmModel(cell.robots[0], cell.gripper)
    S = arm.capsule_segments(np.zeros((4, 6)))
    with pytest.raises(ShapeMismatchError):
        scene.link_distances(
            S,
            arm.capsule_radii,
            T_world_object=np.eye(4),
            exclude_links_from_los=[0],
            exclude_links_from_los_rows=[True],
        )
