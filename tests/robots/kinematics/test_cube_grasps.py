"""Cube grasps: one proper, distinct grasp per face, approaching along −n, pre-grasp backed off along n."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.errors import InvalidInputError
from robots.geometry.se3 import pose_matrix
from robots.kinematics.cube_grasps import (
    FACE_NAMES,
    FACE_NORMALS_OBJECT,
    T_tool_object,
    cube_grasps,
    pregrasp_pose,
)
from robots.kinematics.parallel_gripper import JAW_CLOSING_AXIS_TOOL

unit = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(unit, unit, unit, unit).filter(lambda q: sum(c * c for c in q) > 0.1)
positions = st.tuples(*(st.floats(-2.0, 2.0, allow_nan=False),) * 3)


def test_grasps_are_proper_rotations_at_the_cube_centre_by_default():
    G = cube_grasps(0.06)
    assert G.shape == (6, 4, 4)
    R = G[:, :3, :3]
    np.testing.assert_allclose(np.swapaxes(R, 1, 2) @ R, np.broadcast_to(np.eye(3), (6, 3, 3)), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-15)
    np.testing.assert_array_equal(G[:, :3, 3], 0.0)
    np.testing.assert_array_equal(G[:, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (6, 4)))


def test_face_order_and_tool_z_opposite_to_each_face_normal():
    G = cube_grasps(0.06)
    assert FACE_NAMES == ("+x", "-x", "+y", "-y", "+z", "-z")
    np.testing.assert_array_equal(G[:, :3, 2], -FACE_NORMALS_OBJECT)
    # unique faces: six different approach directions, six different rotations
    assert len({tuple(np.round(z, 9)) for z in G[:, :3, 2]}) == 6
    assert len({tuple(np.round(R, 9).ravel()) for R in G[:, :3, :3]}) == 6


def test_jaws_close_along_an_in_face_axis_fixed_by_the_cycle_x_y_z():
    G = cube_grasps(0.06)
    closing = G[:, :3, :3] @ JAW_CLOSING_AXIS_TOOL  # (6, 3) in the object frame
    expected = np.array([[0, 1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [1, 0, 0], [1, 0, 0]], dtype=float)
    np.testing.assert_array_equal(closing, expected)
    np.testing.assert_allclose(np.sum(closing * FACE_NORMALS_OBJECT, axis=1), 0.0, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(position=positions, orientation=quats, standoff=st.floats(0.0, 0.5))
def test_pregrasp_backs_off_along_the_outward_normal(position, orientation, standoff):
    T_world_object = pose_matrix(position, orientation)
    G = cube_grasps(0.06)
    P = pregrasp_pose(T_world_object, G, standoff)
    normals_world = FACE_NORMALS_OBJECT @ T_world_object[:3, :3].T
    np.testing.assert_allclose(P[:, :3, 3], T_world_object[:3, 3] + standoff * normals_world, atol=1e-12)
    np.testing.assert_allclose(P[:, :3, :3], (T_world_object @ G)[:, :3, :3], atol=1e-15)
    # one grasp at a time gives the same pose
    np.testing.assert_allclose(pregrasp_pose(T_world_object, G[3], standoff), P[3], atol=1e-15)


@settings(max_examples=20, deadline=None)
@given(orientation=quats)
def test_T_tool_object_is_the_inverse_grasp(orientation):
    G = cube_grasps(0.05)
    G_moved = pose_matrix((0.01, -0.02, 0.03), orientation) @ G
    np.testing.assert_allclose(T_tool_object(G_moved) @ G_moved, np.broadcast_to(np.eye(4), (6, 4, 4)), atol=1e-12)


def test_grasp_depth_puts_the_tcp_inside_each_face_and_keeps_opposite_tips_apart():
    G = cube_grasps(0.06, 0.021)
    np.testing.assert_allclose(G[:, :3, 3], 0.009 * FACE_NORMALS_OBJECT, atol=1e-15)
    # opposite faces: the two TCPs (finger-tip planes) are size − 2·depth apart
    assert np.linalg.norm(G[2, :3, 3] - G[3, :3, 3]) == pytest.approx(0.06 - 2 * 0.021)
    with pytest.raises(InvalidInputError):
        cube_grasps(0.06, 0.031)


@pytest.mark.parametrize("size", [0.0, -0.1, float("nan")])
def test_invalid_cube_size_is_refused(size):
    with pytest.raises(InvalidInputError):
        cube_grasps(size)


def test_negative_standoff_is_refused():
    with pytest.raises(InvalidInputError):
        pregrasp_pose(np.eye(4), cube_grasps(0.06)[0], -0.01)
