"""The compiled single-pose se3 twins equal robots.geometry.se3 (the numpy reference) to rounding."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.geometry.se3 import matrix_to_quat, pose_matrix, quat_exp, quat_to_matrix
from robots.geometry.se3_compiled import matrix_quaternion, pose_matrices


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), angle=st.sampled_from([1e-9, 0.3, 2.0, np.pi - 1e-6, np.pi]))
def test_matrix_quaternion_equals_se3_on_every_branch(seed: int, angle: float) -> None:
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    R = quat_to_matrix(quat_exp(angle * axis / np.linalg.norm(axis)))
    T = np.eye(4)
    T[:3, :3] = R
    np.testing.assert_allclose(matrix_quaternion(R), matrix_to_quat(R), rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(matrix_quaternion(T), matrix_quaternion(R))


def test_matrix_quaternion_of_the_axis_flips() -> None:
    for R in (np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])):
        np.testing.assert_array_equal(matrix_quaternion(R), matrix_to_quat(R))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 12))
def test_pose_matrices_equal_se3(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    q = rng.normal(size=(n, 4))  # not unit: both normalise
    np.testing.assert_allclose(pose_matrices(p, q), pose_matrix(p, q), rtol=1e-14, atol=1e-15)


def test_bad_shapes_are_refused() -> None:
    with pytest.raises(ValueError, match="rotation"):
        matrix_quaternion(np.eye(2))
    with pytest.raises(ValueError, match="positions"):
        pose_matrices(np.zeros((2, 3)), np.zeros((3, 4)))
