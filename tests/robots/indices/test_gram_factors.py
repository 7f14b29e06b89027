"""The evaluator's Eq. (4) route: Cholesky factors (SVD near singularities) give the SVD's ψ and guard."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.indices.dexterity_kernel import dexterity_kernel
from robots.indices.gram_factors import GramFactors, scaled_gram_factors
from robots.indices.manipulability import directional_manipulability, scaled_jacobian

L = 0.3


def _jacobian(rng: np.random.Generator, log_cond: float) -> np.ndarray:
    """A (6, 6) J whose scaled J_s has singular values from 1 down to 10^−log_cond."""
    U0, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    V0, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    Js = U0 @ np.diag(np.geomspace(1.0, 10.0**-log_cond, 6)) @ V0.T
    J = Js.copy()
    J[3:] /= L
    return J


def _psi(f: GramFactors, row: int, u: np.ndarray, *, moving: bool = True) -> float:
    """ψ_u of factor row ``row`` through the kernel: one source, one target of density 1."""
    raw = np.empty((1, 1))
    dexterity_kernel(
        f.chol,
        f.svd_slot,
        f.U,
        f.sigma,
        f.below,
        np.array([[[row]]], dtype=np.int64),
        np.ones((1, 1, 1), dtype=bool),
        np.zeros((1, 1, 1), dtype=bool),
        np.ascontiguousarray(u[None, None, None]),
        np.array([[[moving]]]),
        np.ones((1, 1)),
        np.ones((1, 1)),
        np.ones((1, 1), dtype=bool),
        np.ones((1, 1), dtype=bool),
        np.ones(1),
        np.ones(1),
        raw,
        np.empty((1, 1)),
        np.empty(1),
        np.empty(1, dtype=bool),
    )
    return float(raw[0, 0])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), log_cond=st.floats(0.0, 12.0), tr=st.booleans())
def test_psi_and_guard_equal_the_svd(seed: int, log_cond: float, tr: bool) -> None:
    rng = np.random.default_rng(seed)
    m = 3 if tr else 6
    J = np.stack([_jacobian(rng, log_cond), rng.normal(size=(6, 6)), np.full((6, 6), np.nan)])
    valid = np.array([True, True, False])
    s_ref = np.linalg.svd(scaled_jacobian(J[:2], L, translation_only=tr), compute_uv=False)
    threshold = float(rng.uniform(0.5, 2.0) * s_ref[0, -1])
    f = scaled_gram_factors(J, valid, L=L, translation_only=tr, sigma_threshold=threshold)
    for r in range(2):
        if abs(s_ref[r, -1] - threshold) > 1e-9 * threshold:
            assert f.below[r] == (s_ref[r, -1] < threshold)
        u = rng.normal(size=m)
        u /= np.linalg.norm(u)
        Js = scaled_jacobian(J[r], L, translation_only=tr)
        expected = float(directional_manipulability(Js, u))
        assert abs(_psi(f, r, u) - expected) <= 1e-8 * max(expected, 1e-300) + 1e-15
    if s_ref[0, -1] < 1e-3 * s_ref[0, 0]:  # cond(J_s) ≥ 1e3: the SVD route, σ_min exact
        assert f.svd_slot[0] >= 0
        u = rng.normal(size=m)
        assert _psi(f, 0, u / np.linalg.norm(u), moving=False) == f.sigma[f.svd_slot[0], -1]
    assert not f.below[2]
    assert f.svd_slot[2] == -1


def test_dead_axis_blocks_a_direction_along_it() -> None:
    """A singular J_s (rank 5): motion along its dead axis has ψ = 0, motion orthogonal to it does not."""
    rng = np.random.default_rng(7)
    J = _jacobian(rng, 0.5)
    U, s, Vt = np.linalg.svd(scaled_jacobian(J, L))
    s[-1] = 0.0
    Js = U @ np.diag(s) @ Vt
    J = Js.copy()
    J[3:] /= L
    f = scaled_gram_factors(J[None], np.array([True]), L=L, translation_only=False, sigma_threshold=0.01)
    assert f.svd_slot[0] == 0
    assert f.below[0]
    assert _psi(f, 0, U[:, -1]) == 0.0
    assert _psi(f, 0, U[:, 0]) > 0.5 * s[0]


def test_a_source_that_needs_sigma_min_gets_the_svd() -> None:
    rng = np.random.default_rng(3)
    J = np.stack([_jacobian(rng, 1.0), _jacobian(rng, 1.0)])
    f = scaled_gram_factors(
        J,
        np.array([True, True]),
        L=L,
        translation_only=False,
        sigma_threshold=0.0,
        svd_for=np.array([False, True]),
    )
    assert f.svd_slot.tolist() == [-1, 0]
    np.testing.assert_allclose(f.sigma[0, -1], 0.1, rtol=1e-12)
