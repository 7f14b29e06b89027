"""The evaluator's stacked Eqs. (5)–(8) (one pass over every step, from SVD factors) equal the plain loop."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.geometry.se3 import quat_exp
from robots.indices.dexterity_index import step_directions
from robots.indices.distribution_sampling import sample_distribution
from robots.indices.manipulability import scaled_jacobian
from tests.reference.dexterity_index_reference import (
    DexterityStep,
    dexterity_index_reference,
    dexterity_index_stacked,
    guard_sigma_min,
)

L = 0.3
STD = np.array([0.004, 0.004, 0.004, 0.02, 0.02, 0.02])


def _steps(rng: np.random.Generator, C: int, k: int, N: int, M: int, tr: bool) -> list[DexterityStep]:
    positions = np.array([0.4, 0.0, 0.3]) + np.arange(k + 1)[:, None] * rng.normal(scale=0.01, size=3)
    quats = quat_exp(np.arange(k + 1)[:, None] * np.array([0.0, 0.0, 0.01]))
    steps = []
    for i in range(k):
        Mi = 1 if i == 0 else M
        if i == 0:
            cur_pos, cur_q, cur_P = positions[:1], quats[:1], np.ones(1)
        else:
            cur = sample_distribution(positions[i], quats[i], STD * i, Mi, coverage_sigmas=2.0)
            cur_pos, cur_q, cur_P = cur.positions, cur.quaternions, cur.densities
        nxt = sample_distribution(positions[i + 1], quats[i + 1], STD * (i + 1), N, coverage_sigmas=2.0)
        J_next = rng.normal(scale=0.5, size=(C, N, 6, 6))
        steps.append(
            DexterityStep(
                jacobians=rng.normal(scale=0.5, size=(C, Mi, 6, 6)),
                positions=cur_pos,
                quaternions=cur_q,
                densities=cur_P,
                valid=rng.random((C, Mi)) > 0.2,
                next_positions=nxt.positions,
                next_quaternions=nxt.quaternions,
                next_densities=nxt.densities,
                next_valid=rng.random((C, N)) > 0.2,
                next_sigma_min=guard_sigma_min(J_next, L=L, translation_only=tr),
                next_std=STD * (i + 1),
            )
        )
    return steps


def _stacked(steps: list[DexterityStep], tr: bool) -> dict[str, np.ndarray]:
    """The stacked inputs: sources padded to M with zero density and invalid samples."""
    k, C = len(steps), steps[0].jacobians.shape[0]
    M = max(s.jacobians.shape[1] for s in steps)
    m = 3 if tr else 6
    U = np.zeros((C, k, M, m, m))
    sig = np.zeros((C, k, M, m))
    valid = np.zeros((C, k, M), dtype=bool)
    dens = np.zeros((k, M))
    pos = np.zeros((k, M, 3))
    quat = np.zeros((k, M, 4))
    for i, s in enumerate(steps):
        Mi = s.jacobians.shape[1]
        Us, ss, _ = np.linalg.svd(scaled_jacobian(s.jacobians, L, translation_only=tr), full_matrices=False)
        U[:, i, :Mi], sig[:, i, :Mi], valid[:, i, :Mi] = Us, ss, s.valid
        dens[i, :Mi] = s.densities
        pos[i], quat[i] = s.positions[0], s.quaternions[0]
        pos[i, :Mi], quat[i, :Mi] = s.positions, s.quaternions
    u, moving = step_directions(
        pos,
        quat,
        np.stack([s.next_positions for s in steps]),
        np.stack([s.next_quaternions for s in steps]),
        L=L,
        translation_only=tr,
    )
    return {
        "src_U": U,
        "src_sigma": sig,
        "src_valid": valid,
        "src_densities": dens,
        "u": u,
        "moving": moving,
        "next_valid": np.stack([s.next_valid for s in steps], axis=1),
        "next_sigma_min": np.stack([s.next_sigma_min for s in steps], axis=1),
        "next_densities": np.stack([s.next_densities for s in steps]),
        "next_std": np.stack([s.next_std for s in steps]),
    }


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    C=st.integers(1, 4),
    k=st.integers(1, 4),
    N=st.integers(1, 6),
    M=st.integers(1, 5),
    tr=st.booleans(),
    mode=st.sampled_from(["inverse_step", "deviation", "inverse_deviation"]),
)
def test_stacked_equals_plain_loop(seed: int, C: int, k: int, N: int, M: int, tr: bool, mode: str) -> None:
    steps = _steps(np.random.default_rng(seed), C, k, N, M, tr)
    opts = {"L": L, "psi_ref": 0.8, "sigma_threshold": 0.01, "translation_only": tr, "weights": mode}
    a = dexterity_index_stacked(**_stacked(steps, tr), **opts)  # type: ignore[arg-type]
    b = dexterity_index_reference(steps, **opts)  # type: ignore[arg-type]
    np.testing.assert_allclose(a.Phi_steps_raw, b.Phi_steps_raw, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.Phi, b.Phi, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(a.singular, b.singular)
    np.testing.assert_array_equal(a.unreachable_now, b.unreachable_now)
    np.testing.assert_allclose(a.sigma_min, b.sigma_min, rtol=1e-9)
