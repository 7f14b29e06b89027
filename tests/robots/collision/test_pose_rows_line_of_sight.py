"""The compiled per-pose line of sight equals the numpy one, and a bad pose still raises the scene's error."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from config.loader import load_cell
from robots.collision.collision_scene import CollisionScene
from robots.collision.errors import InvalidPoseError
from robots.collision.line_of_sight import line_of_sight_segments, pose_rows_line_of_sight
from robots.geometry.se3 import pose_matrix

_SCENE = CollisionScene(load_cell("inspection"))


def _poses(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.stack([pose_matrix(rng.uniform(-1.0, 1.0, 3), qi) for qi in q])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 20), clearance=st.floats(0.0, 2.0))
def test_equals_the_numpy_line_of_sight(seed: int, n: int, clearance: float) -> None:
    rng = np.random.default_rng(seed)
    T = _poses(rng, n)
    cam = rng.uniform(-1.0, 1.0, 3)
    got = pose_rows_line_of_sight(cam, T, clearance=clearance, rotation_tol=1e-6)
    assert got is not None
    np.testing.assert_allclose(
        got, line_of_sight_segments(cam, T[:, :3, 3], clearance=clearance), rtol=1e-14, atol=1e-15
    )


@pytest.mark.parametrize("bad", ["nan", "row", "scaled", "mirror"])
def test_a_bad_pose_is_refused_with_the_validation_error(bad: str) -> None:
    T = _poses(np.random.default_rng(1), 4)
    if bad == "nan":
        T[2, 0, 3] = np.nan
    elif bad == "row":
        T[2, 3, 0] = 1e-3
    elif bad == "scaled":
        T[2, :3, :3] *= 1.001
    else:
        T[2, :3, 0] *= -1.0
    assert pose_rows_line_of_sight(np.zeros(3), T, clearance=0.07, rotation_tol=1e-6) is None
    S = np.zeros((4, 1, 2, 3))
    S[:, 0, 1, 2] = 0.1
    with pytest.raises(InvalidPoseError):
        _SCENE.link_distances(S, np.array([0.02]), T_world_object=T)
