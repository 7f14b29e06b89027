"""Grasps at several jaw angles per face (``object.jaw_angles_deg``): the face stays, the jaws turn."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from config.loader import load_cell
from config.schema import ObjectConfig
from robots.kinematics.cube_grasps import (
    FACE_NORMALS_OBJECT,
    cube_grasps,
    grasp_faces,
    grasp_name,
    grasp_table,
    n_grasps,
    object_grasps,
    same_face_grasps,
)
from robots.kinematics.parallel_gripper import JAW_CLOSING_AXIS_TOOL


def test_default_is_the_papers_six_grasps_bit_for_bit():
    obj = ObjectConfig()
    np.testing.assert_array_equal(object_grasps(obj), cube_grasps(obj.size, obj.grasp_depth))
    assert n_grasps(obj) == 6
    assert grasp_faces(obj) == (0, 1, 2, 3, 4, 5)


def test_a_90_degree_grasp_keeps_its_face_and_tcp_but_closes_the_jaws_along_another_face_axis():
    obj = ObjectConfig(jaw_angles_deg=(0.0, 90.0))
    G = object_grasps(obj)
    assert G.shape == (12, 4, 4)
    assert n_grasps(obj) == 12
    np.testing.assert_array_equal(G[:6], cube_grasps(obj.size, obj.grasp_depth))  # grasps 0..5 unchanged
    for f in range(6):
        a, b = G[f], G[6 + f]
        np.testing.assert_allclose(b[:3, 3], a[:3, 3], atol=1e-15)  # the same TCP
        np.testing.assert_allclose(b[:3, 2], -FACE_NORMALS_OBJECT[f], atol=1e-15)  # the same approach
        jaw_a, jaw_b = a[:3, :3] @ JAW_CLOSING_AXIS_TOOL, b[:3, :3] @ JAW_CLOSING_AXIS_TOOL
        assert abs(jaw_a @ jaw_b) < 1e-12  # jaws closing 90° apart, both in the face
        assert abs(jaw_b @ FACE_NORMALS_OBJECT[f]) < 1e-12
        np.testing.assert_allclose(np.linalg.det(b[:3, :3]), 1.0, atol=1e-12)
    # faces ±x: at 0° along object y, at 90° along object z (vertical: off the camera's horizontal view)
    np.testing.assert_allclose(np.abs(G[6, :3, :3] @ JAW_CLOSING_AXIS_TOOL), [0.0, 0.0, 1.0], atol=1e-12)
    assert grasp_faces(obj) == (0, 1, 2, 3, 4, 5) * 2
    assert [grasp_name(obj, g) for g in (0, 1, 6, 11)] == ["+x", "-x", "+x@90", "-z@90"]
    assert same_face_grasps(obj, [3]) == frozenset({3, 9})


def test_the_inspection_cell_offers_the_x_faces_also_at_90_degrees_and_the_pipe_cell_six_grasps():
    obj = load_cell("inspection").object
    assert n_grasps(obj) == 8
    assert [grasp_name(obj, g) for g in range(8)] == ["+x", "-x", "+y", "-y", "+z", "-z", "+x@90", "-x@90"]
    assert grasp_table(obj)[6:] == ((0, 90.0), (1, 90.0))
    assert same_face_grasps(obj, [1]) == frozenset({1, 7})
    assert n_grasps(load_cell("pipe").object) == 6


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"jaw_angles_deg": (90.0, 0.0)}, "start with 0"),
        ({"jaw_angles_deg": (0.0, 360.0)}, "within"),
        ({"jaw_angles_deg": (0.0, 90.0, -270.0)}, "distinct"),
        ({"jaw_angles_deg": ()}, "at least 1"),
        ({"initial_grasp": 6}, "below 6"),
        ({"jaw_angles_deg": (0.0, 90.0), "jaw_angle_faces": ("+x", "+x")}, "distinct faces"),
        ({"jaw_angles_deg": (0.0, 90.0), "jaw_angle_faces": ("+x",), "initial_grasp": 7}, "below 7"),
        ({"jaw_angle_faces": ("+w",)}, "jaw_angle_faces"),
    ],
)
def test_bad_jaw_angles_or_initial_grasp_are_clear_errors(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        ObjectConfig(**kwargs)  # type: ignore[arg-type]


def test_initial_grasp_may_name_a_second_angle_grasp():
    assert ObjectConfig(jaw_angles_deg=(0.0, 90.0), initial_grasp=9).initial_grasp == 9
