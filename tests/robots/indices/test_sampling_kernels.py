"""The compiled kernels of Eqs. (4)–(8)'s sampling equal the numpy formulas they replaced, to rounding.

References: robots.geometry.se3 (quat_exp, quat_multiply, quat_normalize, pose_matrix),
:func:`gaussian_density`, :func:`robots.indices.dexterity_index._motion` and the guard core's formula.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.geometry.se3 import pose_matrix, quat_exp, quat_multiply, quat_normalize
from robots.indices.dexterity_index import _CHI2_683, _ZERO_MOTION, guard_core, step_directions
from robots.indices.distribution_sampling import gaussian_density, sample_distribution, unit_design
from tests.reference.dexterity_index_reference import _motion

TOL = 1e-13


def _random_inputs(seed: int, lead: tuple[int, ...], zero_dims: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    p = rng.normal(scale=0.5, size=(*lead, 3))
    q = rng.normal(size=(*lead, 4))  # not unit, w of either sign: the sampler normalises
    d = rng.uniform(0.0, 0.2, size=(*lead, 6))
    d[..., :zero_dims] = 0.0  # point-mass dimensions
    return p, q, d


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    lead=st.sampled_from([(), (1,), (5,), (2, 3)]),
    n=st.integers(1, 24),
    c=st.floats(0.5, 3.0),
    zero_dims=st.integers(0, 6),
)
def test_samples_equal_the_se3_formulas(
    seed: int, lead: tuple[int, ...], n: int, c: float, zero_dims: int
) -> None:
    p, q, d = _random_inputs(seed, lead, zero_dims)
    s = sample_distribution(p, q, d, n, coverage_sigmas=c)
    offsets = (2.0 * unit_design(n) - 1.0) * c * d[..., None, :]
    positions = p[..., None, :] + offsets[..., :3]
    quats = quat_normalize(quat_multiply(quat_exp(offsets[..., 3:]), quat_normalize(q)[..., None, :]))
    np.testing.assert_allclose(s.offsets, offsets, rtol=TOL, atol=1e-16)
    np.testing.assert_allclose(s.positions, positions, rtol=TOL, atol=1e-16)
    np.testing.assert_allclose(s.quaternions, quats, rtol=TOL, atol=1e-15)
    np.testing.assert_allclose(s.densities, gaussian_density(offsets, d[..., None, :]), rtol=1e-12)
    np.testing.assert_allclose(s.poses, pose_matrix(positions, quats), rtol=TOL, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    k=st.integers(1, 4),
    M=st.integers(1, 5),
    N=st.integers(1, 5),
    tr=st.booleans(),
    L=st.floats(0.05, 1.0),
)
def test_step_directions_equal_the_plain_motion(seed: int, k: int, M: int, N: int, tr: bool, L: float) -> None:
    rng = np.random.default_rng(seed)
    src_p = rng.normal(scale=0.1, size=(k, M, 3))
    src_q = quat_normalize(rng.normal(size=(k, M, 4)))
    tgt_p = rng.normal(scale=0.1, size=(k, N, 3))
    tgt_q = quat_normalize(rng.normal(size=(k, N, 4)))
    tgt_p[:, 0] = src_p[:, 0]  # a target on its source: no motion, no direction
    tgt_q[:, 0] = src_q[:, 0]
    u, moving = step_directions(src_p, src_q, tgt_p, tgt_q, L=L, translation_only=tr)
    v = _motion(src_p[:, :, None], src_q[:, :, None], tgt_p[:, None], tgt_q[:, None], L, tr)
    norm = np.linalg.norm(v, axis=-1)
    assert u.shape == (k, M, N, 3 if tr else 6)
    np.testing.assert_array_equal(moving, norm > _ZERO_MOTION)
    assert not moving[:, 0, 0].any()
    expected = np.where(moving[..., None], v / np.maximum(norm, _ZERO_MOTION)[..., None], 0.0)
    np.testing.assert_allclose(u, expected, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(u[moving], axis=-1), 1.0, rtol=1e-14)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), lead=st.sampled_from([(), (3,), (2, 2)]), zero_dims=st.integers(0, 6))
def test_guard_core_equals_the_chi2_formula(seed: int, lead: tuple[int, ...], zero_dims: int) -> None:
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.01, 0.1, size=(*lead, 6))
    d[..., :zero_dims] = 0.0
    x = rng.normal(size=(*lead, 20, 6)) * d[..., None, :] * 1.3
    live = d[..., None, :] > 0.0
    z2 = np.sum(np.where(live, (x / np.where(live, d[..., None, :], 1.0)) ** 2, 0.0), axis=-1)
    D = np.sum(live, axis=-1)
    expected = (D == 0) | (z2 <= np.asarray(_CHI2_683)[np.clip(D - 1, 0, 5)] * (1.0 + 1e-12))
    got = guard_core(x, d)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(guard_core(x, d, validate=False), got)
