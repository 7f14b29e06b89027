"""Eqs. (3)–(4): manipulability and directional manipulability against independent numpy formulas."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.indices.index_errors import IndexInputError
from robots.indices.manipulability import (
    directional_manipulability,
    manipulability,
    scaled_jacobian,
    velocity_ellipsoid,
)


def _random_jacobian(seed: int, rows: int = 6) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(rows, 6))


def _unit(rng: np.random.Generator, m: int) -> np.ndarray:
    v = rng.normal(size=m)
    return v / np.linalg.norm(v)


def _jacobian_with_singular_values(sigma: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """J = U·diag(σ)·Vᵀ with random orthonormal U (m, m), V (6, 6); returns (J, U)."""
    rng = np.random.default_rng(seed)
    m = sigma.shape[0]
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    S = np.zeros((m, 6))
    S[:, :m] = np.diag(sigma)
    return U @ S @ V.T, U


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), rows=st.sampled_from([3, 6]))
def test_psi_equals_inverse_norm_of_pseudo_inverse(seed: int, rows: int) -> None:
    J = _random_jacobian(seed, rows)
    u = _unit(np.random.default_rng(seed + 1), rows)
    expected = 1.0 / np.linalg.norm(np.linalg.pinv(J) @ u)
    assert directional_manipulability(J, u) == pytest.approx(expected, rel=1e-9)
    # and the printed-form definition with (J·Jᵀ)⁻¹: solving with J·Jᵀ squares the condition number, so the
    # reference itself is only accurate to about cond(J)²·ε
    reference_rel = max(1e-8, 10.0 * np.linalg.cond(J) ** 2 * np.finfo(float).eps)
    assert directional_manipulability(J, u) == pytest.approx(
        1.0 / np.sqrt(u @ np.linalg.solve(J @ J.T, u)), rel=reference_rel
    )


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_psi_along_a_principal_axis_is_that_singular_value(seed: int) -> None:
    sigma = np.sort(np.random.default_rng(seed).uniform(0.05, 2.0, size=6))[::-1]
    J, U = _jacobian_with_singular_values(sigma, seed)
    for i in range(6):
        assert directional_manipulability(J, U[:, i]) == pytest.approx(sigma[i], rel=1e-9)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), rows=st.sampled_from([3, 6]))
def test_manipulability_is_product_of_singular_values_and_sqrt_det(seed: int, rows: int) -> None:
    J = _random_jacobian(seed, rows)
    w = manipulability(J)
    assert w == pytest.approx(np.prod(np.linalg.svd(J, compute_uv=False)), rel=1e-9)
    assert w == pytest.approx(np.sqrt(np.linalg.det(J @ J.T)), rel=1e-7)


def test_manipulability_is_batched() -> None:
    J = np.stack([_random_jacobian(s) for s in range(5)]).reshape(5, 6, 6)
    np.testing.assert_allclose(manipulability(J), [manipulability(j) for j in J])


def test_printed_force_ellipsoid_formula_overrates_directions_between_axes() -> None:
    # σ = (2, 0.5): the velocity ellipsoid's radius halfway between the axes is 1/√(½/4 + ½/0.25) ≈ 0.686,
    # the printed √(uᵀJJᵀu) gives √(½·4 + ½·0.25) ≈ 1.458, more than twice as dexterous as it is.
    sigma = np.array([2.0, 0.5, 1.0])
    J, U = _jacobian_with_singular_values(sigma, seed=3)
    u = (U[:, 0] + U[:, 1]) / np.sqrt(2.0)
    psi = directional_manipulability(J, u)
    printed = np.sqrt(u @ J @ J.T @ u)
    assert psi == pytest.approx(1.0 / np.sqrt(0.5 / 4.0 + 0.5 / 0.25), rel=1e-9)
    assert printed == pytest.approx(np.sqrt(0.5 * 4.0 + 0.5 * 0.25), rel=1e-9)
    assert printed > 2.0 * psi
    # on the axes both agree: the error is only between them
    assert np.sqrt(U[:, 1] @ J @ J.T @ U[:, 1]) == pytest.approx(directional_manipulability(J, U[:, 1]))


def test_psi_goes_to_zero_smoothly_as_sigma_min_vanishes() -> None:
    values = []
    for s_min in [0.5, 0.1, 0.01, 1e-3, 1e-5, 1e-8]:
        J, U = _jacobian_with_singular_values(np.array([1.5, 1.0, 0.8, 0.6, 0.4, s_min]), seed=11)
        u = (U[:, 5] + U[:, 0]) / np.sqrt(2.0)  # a component along the vanishing axis
        values.append(float(directional_manipulability(J, u)))
    assert all(np.isfinite(values))
    assert all(a > b for a, b in itertools.pairwise(values))
    assert values[-1] < 1e-7
    # ψ ≈ σ_min/|c| near the singularity: continuous, not a step
    assert values[-2] == pytest.approx(1e-5 * np.sqrt(2.0), rel=1e-3)


def test_exactly_singular_jacobian_gives_zero_along_and_finite_across() -> None:
    J, U = _jacobian_with_singular_values(np.array([1.5, 1.0, 0.8, 0.6, 0.4, 0.0]), seed=5)
    along = directional_manipulability(J, U[:, 5])
    across = directional_manipulability(J, U[:, 2])
    assert along == 0.0
    assert across == pytest.approx(0.8, rel=1e-9)


def test_scaled_jacobian_scales_rotation_rows_or_keeps_translation() -> None:
    J = _random_jacobian(2)
    Js = scaled_jacobian(J, 0.3)
    np.testing.assert_allclose(Js, np.diag([1, 1, 1, 0.3, 0.3, 0.3]) @ J)
    np.testing.assert_allclose(scaled_jacobian(J, 0.3, translation_only=True), J[:3])


def test_velocity_ellipsoid_axes_and_radii() -> None:
    sigma = np.array([0.9, 0.4, 0.1])
    J3, _ = _jacobian_with_singular_values(sigma, seed=8)
    axes, radii = velocity_ellipsoid(J3)
    np.testing.assert_allclose(radii, sigma, rtol=1e-9)
    np.testing.assert_allclose(axes.T @ axes, np.eye(3), atol=1e-12)
    assert np.linalg.det(axes) == pytest.approx(1.0)
    for i in range(3):  # each axis's radius is ψ along it
        assert directional_manipulability(J3, axes[:, i]) == pytest.approx(sigma[i], rel=1e-9)


def test_bad_input_is_refused() -> None:
    J = _random_jacobian(1)
    with pytest.raises(IndexInputError, match="unit"):
        directional_manipulability(J, np.ones(6))
    with pytest.raises(IndexInputError, match="shape"):
        directional_manipulability(J, np.ones(3) / np.sqrt(3))
    bad = J.copy()
    bad[0, 0] = np.nan
    with pytest.raises(IndexInputError, match="NaN"):
        manipulability(bad)
    with pytest.raises(IndexInputError):
        scaled_jacobian(J, -1.0)
