"""The drawn ellipsoid is the manipulability ellipsoid: every point of the scaled, turned sphere satisfies
xᵀ (U Σ² Uᵀ)⁻¹ x = 1 (Eqs. 3–4), whatever the SVD's sign conventions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from console.ellipsoids import ellipsoid_pose
from robots.geometry.se3 import quat_to_matrix
from robots.selection.selection_result import ManipulabilityEllipsoid

jacobians = arrays(np.float64, (3, 6), elements=st.floats(-2.0, 2.0, allow_nan=False))


@settings(max_examples=150, deadline=None)
@given(jacobians, st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_unit_sphere_maps_onto_the_ellipsoid_of_the_jacobian(J: np.ndarray, cx: float, cy: float, cz) -> None:
    U, s, _ = np.linalg.svd(J)
    if s.min() < 1e-3:
        return  # near-singular: the quadratic form below is ill-conditioned, nothing to check
    e = ManipulabilityEllipsoid(center=np.array([cx, cy, cz]), axes=U, radii=s)
    pose = ellipsoid_pose(e)
    R = quat_to_matrix(pose.wxyz)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-9)
    rng = np.random.default_rng(0)
    unit = rng.normal(size=(64, 3))
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    world = (R @ (unit * pose.scale).T).T  # sphere point → scaled → turned, relative to the centre
    A = J @ J.T  # = U Σ² Uᵀ
    quad = np.einsum("ni,ij,nj->n", world, np.linalg.inv(A), world)
    np.testing.assert_allclose(quad, 1.0, rtol=1e-6)
    np.testing.assert_allclose(pose.position, [cx, cy, cz])


def test_bad_ellipsoids_are_refused() -> None:
    good = ManipulabilityEllipsoid(center=np.zeros(3), axes=np.eye(3), radii=np.ones(3))
    ellipsoid_pose(good)
    with pytest.raises(ValueError, match="non-finite"):
        ellipsoid_pose(ManipulabilityEllipsoid(center=np.zeros(3), axes=np.eye(3), radii=np.array([1, np.nan, 1])))
    with pytest.raises(ValueError, match="shapes"):
        ellipsoid_pose(ManipulabilityEllipsoid(center=np.zeros(3), axes=np.eye(2), radii=np.ones(2)))


def test_a_singular_direction_stays_visible() -> None:
    flat = ManipulabilityEllipsoid(center=np.zeros(3), axes=np.eye(3), radii=np.array([1.0, 0.5, 0.0]))
    assert ellipsoid_pose(flat).scale.min() > 0.0
