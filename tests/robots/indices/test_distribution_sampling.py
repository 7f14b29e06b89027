"""Samples of Ω(p, d): deterministic, inside ±c·d, one per stratum per dimension, Gaussian densities."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.geometry.se3 import quat_conjugate, quat_exp, quat_log, quat_multiply
from robots.indices.distribution_sampling import gaussian_density, sample_distribution, unit_design
from robots.indices.index_errors import IndexInputError

P = np.array([0.4, -0.1, 0.3])
Q = quat_exp(np.array([0.2, -0.5, 0.9]))
D = np.array([0.01, 0.02, 0.005, 0.05, 0.1, 0.02])


def test_same_samples_every_call() -> None:
    a = sample_distribution(P, Q, D, 16, coverage_sigmas=2.0)
    b = sample_distribution(P, Q, D, 16, coverage_sigmas=2.0)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.quaternions, b.quaternions)
    np.testing.assert_array_equal(a.densities, b.densities)


@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 64), c=st.floats(0.5, 3.0))
def test_samples_stay_within_c_d_and_offsets_match_poses(n: int, c: float) -> None:
    s = sample_distribution(P, Q, D, n, coverage_sigmas=c)
    assert s.positions.shape == (n, 3)
    assert s.quaternions.shape == (n, 4)
    assert s.densities.shape == (n,)
    assert np.all(np.abs(s.offsets) <= c * D + 1e-15)
    np.testing.assert_allclose(s.positions - P, s.offsets[:, :3], atol=1e-15)
    # orientation offset is a world-frame rotation vector: q_k ⊗ q⁻¹ = exp(r_k)
    r = quat_log(quat_multiply(s.quaternions, quat_conjugate(Q)))
    np.testing.assert_allclose(r, s.offsets[:, 3:], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(s.quaternions, axis=-1), 1.0)


@pytest.mark.parametrize("n", [1, 5, 16, 37])
def test_every_stratum_of_every_dimension_is_hit_once(n: int) -> None:
    h = unit_design(n)
    for j in range(6):
        strata = np.floor(h[:, j] * n).astype(int)
        assert sorted(strata.tolist()) == list(range(n))
    s = sample_distribution(P, Q, D, n, coverage_sigmas=2.0)
    np.testing.assert_allclose(s.positions.mean(axis=0), P, atol=1e-15)  # centred


def test_design_spreads_jointly_in_2d_projections() -> None:
    # a Latin hypercube could still put every point on the diagonal (4 of the 16 cells of a 4×4 grid);
    # Halton ranks spread: every 2-D projection of 16 points hits at least half of the cells
    h = unit_design(16)
    for a in range(6):
        for b in range(a + 1, 6):
            cells = {(int(x * 4), int(y * 4)) for x, y in h[:, [a, b]]}
            assert len(cells) >= 8, (a, b, len(cells))


def test_density_ratios_are_gaussian() -> None:
    s = sample_distribution(P, Q, D, 16, coverage_sigmas=2.0)
    z2 = np.sum((s.offsets / D) ** 2, axis=-1)
    np.testing.assert_allclose(s.densities / s.densities[0], np.exp(-0.5 * (z2 - z2[0])), rtol=1e-10)
    # the absolute value is the normalised 6-D density
    peak = gaussian_density(np.zeros(6), D)
    assert peak == pytest.approx(1.0 / ((2 * np.pi) ** 3 * np.prod(D)), rel=1e-12)


def test_zero_deviation_dimension_is_a_point_mass() -> None:
    d = D.copy()
    d[3:] = 0.0
    s = sample_distribution(P, Q, d, 8, coverage_sigmas=2.0)
    np.testing.assert_allclose(s.quaternions, np.broadcast_to(Q, (8, 4)), atol=1e-15)
    assert np.all(np.isfinite(s.densities))
    assert np.all(s.densities > 0)


def test_leading_axes_are_kept() -> None:
    Ps = np.stack([P, P + 0.1, P - 0.1])
    Qs = np.stack([Q, Q, Q])
    Ds = np.stack([D, 2 * D, D])
    s = sample_distribution(Ps, Qs, Ds, 16, coverage_sigmas=2.0)
    assert s.positions.shape == (3, 16, 3)
    assert s.densities.shape == (3, 16)
    one = sample_distribution(Ps[1], Qs[1], Ds[1], 16, coverage_sigmas=2.0)
    np.testing.assert_allclose(s.positions[1], one.positions)
    np.testing.assert_allclose(s.densities[1], one.densities)


def test_bad_input_is_refused() -> None:
    with pytest.raises(IndexInputError, match="≥ 0"):
        sample_distribution(P, Q, -D, 4, coverage_sigmas=2.0)
    with pytest.raises(IndexInputError, match="NaN"):
        sample_distribution(np.array([np.nan, 0, 0]), Q, D, 4, coverage_sigmas=2.0)
    with pytest.raises(IndexInputError):
        sample_distribution(P, Q, D, 0, coverage_sigmas=2.0)
