"""The constant-body-twist extrapolation behind the look-ahead: exact for turns, carries and screws."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.errors import InvalidInputError
from robots.geometry.se3 import pose_matrix, quat_exp
from robots.prediction.motion_extrapolation import body_twist, extrapolate_poses


def _pose(p, rotvec) -> np.ndarray:
    return pose_matrix(np.asarray(p, dtype=float), quat_exp(np.asarray(rotvec, dtype=float)))


def test_a_turn_about_the_objects_own_axis_keeps_its_position() -> None:
    T0 = _pose([0.0, 0.0, 0.45], [0.0, 0.0, 0.0])
    T1 = _pose([0.0, 0.0, 0.45], [0.0, 0.0, 0.25 * 0.72])  # 0.25 rad/s about z for the predictor's 0.72 s
    v, w = body_twist(T0, T1, 0.72)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    np.testing.assert_allclose(w, [0.0, 0.0, 0.25], atol=1e-12)
    T = extrapolate_poses(T0, v, w, [4.0])[0]
    np.testing.assert_allclose(T[:3, 3], [0.0, 0.0, 0.45], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], _pose([0, 0, 0], [0.0, 0.0, 1.0])[:3, :3], atol=1e-12)


def test_an_orbit_turning_with_the_object_stays_on_its_circle() -> None:
    c, r, omega = np.array([0.3, 0.0, 0.4]), 0.15, 0.3  # a pipe along x at c, the object orbiting it

    def orbit(t: float) -> np.ndarray:
        a = omega * t
        return _pose(c + r * np.array([0.0, math.cos(a), math.sin(a)]), [a, 0.0, 0.0])

    v, w = body_twist(orbit(0.0), orbit(0.72), 0.72)
    for t, T in zip((1.0, 3.0, 6.0), extrapolate_poses(orbit(0.0), v, w, [1.0, 3.0, 6.0]), strict=True):
        np.testing.assert_allclose(T, orbit(t), atol=1e-10)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3),
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.floats(0.1, 2.0),
)
def test_extrapolating_the_twist_for_its_own_time_gives_back_the_end_pose(p, rotvec, dt) -> None:
    T0 = _pose([0.1, -0.2, 0.4], [0.3, -0.1, 0.2])
    T1 = T0 @ _pose(p, rotvec)
    v, w = body_twist(T0, T1, dt)
    np.testing.assert_allclose(extrapolate_poses(T0, v, w, [dt])[0], T1, atol=1e-9)


def test_bad_input_is_refused() -> None:
    T0 = np.eye(4)
    with pytest.raises(InvalidInputError):
        body_twist(T0, T0, 0.0)
    with pytest.raises(InvalidInputError):
        extrapolate_poses(T0, np.zeros(3), np.zeros(3), [math.nan])
