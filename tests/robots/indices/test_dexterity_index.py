"""Eqs. (5)–(8): predictive dexterity Φ, batched vs. the plain loop, near singularities, guard, validity."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.geometry.se3 import quat_exp
from robots.indices.dexterity_index import horizon_weights, psi_reference_from_jacobians
from robots.indices.distribution_sampling import sample_distribution
from robots.indices.index_errors import IndexInputError
from tests.reference.dexterity_index_reference import (
    DexterityStep,
    dexterity_index,
    dexterity_index_reference,
    guard_sigma_min,
)

L = 0.3
STD = np.array([0.004, 0.004, 0.004, 0.02, 0.02, 0.02])


def _trajectory(k: int, step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """k+1 poses along a straight line: positions (k+1, 3), quaternions (k+1, 4) turning about z."""
    positions = np.array([0.4, 0.0, 0.3]) + np.arange(k + 1)[:, None] * step[None, :]
    quats = quat_exp(np.arange(k + 1)[:, None] * np.array([0.0, 0.0, 0.01]))
    return positions, quats


def _steps(
    jac_of_step: list[np.ndarray],
    *,
    k: int,
    N: int,
    M: int,
    step: np.ndarray,
    valid_of_step: list[tuple[np.ndarray, np.ndarray]] | None = None,
    translation_only: bool = False,
) -> list[DexterityStep]:
    """Steps for C candidates: jac_of_step[i] has shape (C, M_i + N, 6, 6): the M_i source then N targets."""
    positions, quats = _trajectory(k, step)
    steps = []
    for i in range(k):
        Mi = 1 if i == 0 else M
        cur = sample_distribution(positions[i], quats[i], STD * i, Mi, coverage_sigmas=2.0)
        if i == 0:  # the current pose: one sample, itself
            cur_pos, cur_q, cur_P = positions[:1], quats[:1], np.ones(1)
        else:
            cur_pos, cur_q, cur_P = cur.positions, cur.quaternions, cur.densities
        nxt = sample_distribution(positions[i + 1], quats[i + 1], STD * (i + 1), N, coverage_sigmas=2.0)
        J = jac_of_step[i]
        C = J.shape[0]
        valid, next_valid = valid_of_step[i] if valid_of_step else (np.ones((C, Mi), bool), np.ones((C, N), bool))
        steps.append(
            DexterityStep(
                jacobians=J[:, :Mi],
                positions=cur_pos,
                quaternions=cur_q,
                densities=cur_P,
                valid=valid,
                next_positions=nxt.positions,
                next_quaternions=nxt.quaternions,
                next_densities=nxt.densities,
                next_valid=next_valid,
                next_sigma_min=guard_sigma_min(J[:, Mi:], L=L, translation_only=translation_only),
                next_std=STD * (i + 1),
            )
        )
    return steps


def _jacobian_with_singular_values(sigma: np.ndarray, U: np.ndarray, seed: int) -> np.ndarray:
    """Object Jacobian J (6, 6) whose *scaled* Jacobian diag(I3, L·I3)·J is U·diag(σ)·Vᵀ."""
    V, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(6, 6)))
    Js = U @ np.diag(sigma) @ V.T
    return np.diag([1, 1, 1, 1 / L, 1 / L, 1 / L]) @ Js


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    C=st.integers(1, 4),
    k=st.integers(1, 3),
    N=st.integers(1, 6),
    M=st.integers(1, 5),
    translation_only=st.booleans(),
    mode=st.sampled_from(["inverse_step", "deviation", "inverse_deviation"]),
)
def test_batched_equals_plain_loop(
    seed: int, C: int, k: int, N: int, M: int, translation_only: bool, mode: str
) -> None:
    rng = np.random.default_rng(seed)
    jac = [rng.normal(scale=0.5, size=(C, (1 if i == 0 else M) + N, 6, 6)) for i in range(k)]
    validity = [(rng.random((C, 1 if i == 0 else M)) > 0.2, rng.random((C, N)) > 0.2) for i in range(k)]
    steps = _steps(
        jac, k=k, N=N, M=M, step=rng.normal(scale=0.01, size=3), valid_of_step=validity,
        translation_only=translation_only,
    )  # fmt: skip
    kwargs = {"L": L, "psi_ref": 1.0, "sigma_threshold": 0.01, "translation_only": translation_only}
    a = dexterity_index(steps, weights=mode, **kwargs)  # type: ignore[arg-type]
    b = dexterity_index_reference(steps, weights=mode, **kwargs)  # type: ignore[arg-type]
    np.testing.assert_allclose(a.Phi_steps_raw, b.Phi_steps_raw, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.Phi, b.Phi, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(a.singular, b.singular)
    np.testing.assert_array_equal(a.unreachable_now, b.unreachable_now)
    np.testing.assert_allclose(a.sigma_min, b.sigma_min, rtol=1e-12)
    assert np.all((a.Phi >= 0.0) & (a.Phi <= 1.0))


def test_phi_falls_toward_a_singularity_along_the_motion() -> None:
    # the object moves along world x; the scaled Jacobian's weakest axis is world x with σ = s
    k, N, M = 3, 16, 16
    phis = []
    for s in [1.0, 0.5, 0.2, 0.1, 0.05, 0.03]:
        J = _jacobian_with_singular_values(np.array([s, 1.2, 1.1, 1.0, 0.9, 0.8]), np.eye(6), seed=1)
        jac = [np.broadcast_to(J, (1, (1 if i == 0 else M) + N, 6, 6)).copy() for i in range(k)]
        steps = _steps(jac, k=k, N=N, M=M, step=np.array([0.02, 0.0, 0.0]))
        r = dexterity_index(steps, L=L, psi_ref=1.2, sigma_threshold=0.02)
        phis.append(float(r.Phi[0]))
        assert not r.singular[0]
    assert all(a > b for a, b in itertools.pairwise(phis)), phis
    assert phis[0] > 0.5
    assert phis[-1] < 0.1
    # past the threshold the guard zeroes it
    J = _jacobian_with_singular_values(np.array([0.015, 1.2, 1.1, 1.0, 0.9, 0.8]), np.eye(6), seed=1)
    jac = [np.broadcast_to(J, (1, (1 if i == 0 else M) + N, 6, 6)).copy() for i in range(k)]
    r = dexterity_index(_steps(jac, k=k, N=N, M=M, step=np.array([0.02, 0.0, 0.0])), L=L, psi_ref=1.2,
                        sigma_threshold=0.02)  # fmt: skip
    assert r.singular[0]
    assert r.Phi[0] == 0.0


def test_motion_across_the_weak_axis_is_not_penalised() -> None:
    # same weak x axis (σ = 0.05), but the object moves along y: anisotropy matters, w alone would not see it
    k, N, M = 2, 16, 8
    J = _jacobian_with_singular_values(np.array([0.05, 1.0, 1.0, 1.0, 1.0, 1.0]), np.eye(6), seed=2)
    jac = [np.broadcast_to(J, (1, (1 if i == 0 else M) + N, 6, 6)).copy() for i in range(k)]
    along_x = dexterity_index(_steps(jac, k=k, N=N, M=M, step=np.array([0.02, 0, 0])), L=L, psi_ref=1.0,
                              sigma_threshold=0.02)  # fmt: skip
    along_y = dexterity_index(_steps(jac, k=k, N=N, M=M, step=np.array([0, 0.02, 0])), L=L, psi_ref=1.0,
                              sigma_threshold=0.02)  # fmt: skip
    # the sample spread mixes in other directions, so not the full ratio 1/0.05
    assert along_y.Phi[0] > 3.0 * along_x.Phi[0]


def test_unreachable_current_pose_and_targets() -> None:
    k, N, M, C = 2, 8, 4, 3
    rng = np.random.default_rng(4)
    jac = [np.broadcast_to(np.eye(6), (C, (1 if i == 0 else M) + N, 6, 6)).copy() for i in range(k)]
    validity = [(np.ones((C, 1 if i == 0 else M), bool), np.ones((C, N), bool)) for i in range(k)]
    validity[0][0][1, 0] = False  # candidate 1: no IK at the current pose
    validity[1][1][2, :] = False  # candidate 2: no target sample of the last step is reachable
    validity[0][1][0, :4] = False  # candidate 0: half the first targets unreachable
    step = rng.normal(scale=0.01, size=3)
    steps = _steps(jac, k=k, N=N, M=M, step=step, valid_of_step=validity)
    full = dexterity_index(_steps(jac, k=k, N=N, M=M, step=step), L=L, psi_ref=1.0, sigma_threshold=0.02)
    # no IK → no configuration: the caller may leave NaN there
    steps[0] = DexterityStep(**{**steps[0].__dict__, "jacobians": np.where(validity[0][0][..., None, None],
                             steps[0].jacobians, np.nan)})  # fmt: skip
    steps[1] = DexterityStep(**{**steps[1].__dict__, "next_sigma_min": np.where(validity[1][1],
                             steps[1].next_sigma_min, np.nan)})  # fmt: skip
    r = dexterity_index(steps, L=L, psi_ref=1.0, sigma_threshold=0.02)
    ref = dexterity_index_reference(steps, L=L, psi_ref=1.0, sigma_threshold=0.02)
    np.testing.assert_allclose(r.Phi, ref.Phi, rtol=1e-12)
    assert r.unreachable_now.tolist() == [False, True, False]
    assert r.Phi[1] == 0.0
    assert r.Phi[2] == 0.0
    assert 0.0 < r.Phi[0] < full.Phi[0]


def test_normalisation_by_sum_of_densities_does_not_shrink_with_n() -> None:
    # isotropic scaled Jacobian: ψ = 1 in every direction, so Φ_{i,i+1} = 1 for any N (the printed N·ΣP
    # normalisation would give 1/N)
    J = _jacobian_with_singular_values(np.ones(6), np.eye(6), seed=3)
    for N in (1, 4, 16, 64):
        jac = [np.broadcast_to(J, (1, (1 if i == 0 else 4) + N, 6, 6)).copy() for i in range(2)]
        r = dexterity_index(
            _steps(jac, k=2, N=N, M=4, step=np.array([0.01, 0, 0])), L=L, psi_ref=1.0, sigma_threshold=0.0
        )
        np.testing.assert_allclose(r.Phi_steps_raw, 1.0, rtol=1e-12)
        assert r.Phi[0] == pytest.approx(1.0)


def test_horizon_weights() -> None:
    w = horizon_weights(np.ones((4, 6)), L=L, mode="inverse_step")
    np.testing.assert_allclose(w, np.array([1, 1 / 2, 1 / 3, 1 / 4]) / (25 / 12))
    d = np.stack([STD, 2 * STD, 4 * STD])
    w = horizon_weights(d, L=L, mode="inverse_deviation")
    np.testing.assert_allclose(w, np.array([1, 0.5, 0.25]) / 1.75)
    # the paper's words: "proportional to the deviation of their probability distribution"
    w = horizon_weights(d, L=L, mode="deviation")
    np.testing.assert_allclose(w, np.array([1, 2, 4]) / 7.0)
    assert np.all(np.diff(w) > 0.0)  # the later, less certain steps weigh more
    np.testing.assert_allclose(horizon_weights(np.zeros((4, 6)), L=L, mode="deviation"), 0.25)


def test_psi_reference_is_a_percentile_of_sigma_max() -> None:
    rng = np.random.default_rng(0)
    J = rng.normal(size=(200, 6, 6))
    smax = np.linalg.svd(np.diag([1, 1, 1, L, L, L]) @ J, compute_uv=False)[:, 0]
    assert psi_reference_from_jacobians(J, L, 95.0) == pytest.approx(np.percentile(smax, 95.0))


def test_bad_input_is_refused() -> None:
    jac = [np.broadcast_to(np.eye(6), (1, 1 + 4, 6, 6)).copy()]
    steps = _steps(jac, k=1, N=4, M=4, step=np.array([0.01, 0, 0]))
    with pytest.raises(IndexInputError, match="psi_ref"):
        dexterity_index(steps, L=L, psi_ref=0.0, sigma_threshold=0.02)
    with pytest.raises(IndexInputError, match="steps"):
        dexterity_index([], L=L, psi_ref=1.0, sigma_threshold=0.02)
    bad = DexterityStep(**{**steps[0].__dict__, "next_valid": np.ones((2, 4), bool)})
    with pytest.raises(IndexInputError, match="next_valid"):
        dexterity_index([bad], L=L, psi_ref=1.0, sigma_threshold=0.02)
