"""The forms of Eqs. (5)–(8) the service does not run, kept as references for the tests and benchmarks.

The service's Φ is :func:`robots.indices.dexterity_kernel.dexterity_kernel`, which
:class:`robots.selection.evaluator.Evaluator` calls with the step directions of
:func:`robots.indices.dexterity_index.step_directions` and Cholesky factors of the scaled Jacobians. Here:

- :func:`dexterity_index`: the equations batched in numpy, one SVD per source sample (the module docstring
  of :mod:`robots.indices.dexterity_index` states the equations and the choices made);
- :func:`dexterity_index_reference`: the same, one sample at a time in plain loops, ψ = 1/‖J⁺u‖ from numpy's
  pseudo-inverse (independent of the SVD path);
- :func:`dexterity_index_stacked`: every step stacked on one axis, through the service's kernel with SVD
  factors (the bridge the tests compare the kernel across).

Moved here from ``robots/indices/dexterity_index.py`` (issue 14): the production package keeps one form per
equation, as the OPW IK's numpy reference (``tests/robots/kinematics/opw_numpy_reference.py``) did before.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.geometry.se3 import quat_conjugate, quat_log, quat_multiply
from robots.indices.dexterity_index import _ZERO_MOTION, HorizonWeights, horizon_weights
from robots.indices.dexterity_kernel import dexterity_kernel
from robots.indices.index_errors import IndexInputError
from robots.indices.manipulability import directional_manipulability_svd, scaled_jacobian
from robots.kernel_arrays import as_kernel_array, as_kernel_bools

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class DexterityStep:
    """What one horizon step i → i+1 needs, for C candidates. Sample poses are the object's: shared by all."""

    jacobians: Array
    """(C, M_i, 6, 6) object Jacobians (rows v then ω, world-aligned, unscaled) at the samples of p_i;
    any value (NaN too) where ``valid`` is False."""
    positions: Array
    """(M_i, 3) the samples p_{i,m} [m]."""
    quaternions: Array
    """(M_i, 4) their orientations, wxyz."""
    densities: Array
    """(M_i,) P(p_{i,m}) under Ω(p_i, d_i) (any positive scale)."""
    valid: BoolArray
    """(C, M_i) bool: the candidate has an IK solution at p_{i,m}."""
    next_positions: Array
    """(N, 3) the samples p_{i+1,k} [m]."""
    next_quaternions: Array
    """(N, 4) wxyz."""
    next_densities: Array
    """(N,) P(p_{i+1,k}) under Ω(p_{i+1}, d_{i+1})."""
    next_valid: BoolArray
    """(C, N) bool: IK solution at p_{i+1,k}."""
    next_sigma_min: Array
    """(C, N) σ_min of the scaled Jacobian at p_{i+1,k} (see :func:`guard_sigma_min`), for the guard;
    any value where ``next_valid`` is False."""
    next_std: Array
    """(6,) d_{i+1}: 3 position [m], 3 orientation [rad]; used by the deviation-based horizon weights."""
    guard: BoolArray | None = None
    """(M_i,) the sources inside the singularity guard's core (:func:`guard_core`); None: every sample."""
    next_guard: BoolArray | None = None
    """(N,) the targets inside the guard's core; None: every sample."""


@dataclass(frozen=True)
class DexterityResult:
    """Φ and its parts for C candidates over k steps."""

    Phi: Array
    """(C,) predictive dexterity in [0, 1]."""
    Phi_steps: Array
    """(C, k) Φ_{i,i+1}/ψ_ref clipped to [0, 1]."""
    Phi_steps_raw: Array
    """(C, k) Φ_{i,i+1} before normalisation [m/s per rad/s]."""
    weights: Array
    """(k,) ω_i, summing to 1."""
    singular: BoolArray
    """(C,) the singularity guard zeroed Φ."""
    unreachable_now: BoolArray
    """(C,) no IK solution at the current pose (step 0's single sample)."""
    sigma_min: Array
    """(C,) smallest σ_min of the scaled Jacobian over every reachable sample seen (inf if none)."""


def guard_sigma_min(J: npt.ArrayLike, *, L: float, translation_only: bool = False) -> Array:
    """σ_min (…,) of the scaled Jacobians ``diag(I3, L·I3)·J`` (…, 6, 6) (or their 3 linear rows)."""
    Js = scaled_jacobian(J, L, translation_only=translation_only)
    return np.asarray(np.linalg.svd(Js, compute_uv=False)[..., -1], dtype=np.float64)


def _check_step(i: int, s: DexterityStep) -> tuple[int, int, int]:
    """Validate one step's shapes; returns (C, M_i, N)."""
    J = np.asarray(s.jacobians)
    if J.ndim != 4 or J.shape[-2:] != (6, 6):
        raise IndexInputError(f"steps[{i}].jacobians", f"expected (C, M_i, 6, 6), got {J.shape}")
    C, M = J.shape[:2]
    N = np.asarray(s.next_densities).shape[0] if np.asarray(s.next_densities).ndim == 1 else -1
    expected = {
        "positions": (M, 3),
        "quaternions": (M, 4),
        "densities": (M,),
        "valid": (C, M),
        "next_positions": (N, 3),
        "next_quaternions": (N, 4),
        "next_densities": (N,),
        "next_valid": (C, N),
        "next_sigma_min": (C, N),
        "next_std": (6,),
    }
    for name, shape in expected.items():
        a = np.asarray(getattr(s, name))
        if a.shape != shape:
            raise IndexInputError(f"steps[{i}].{name}", f"expected shape {shape}, got {a.shape}")
        if name == "next_sigma_min":  # only reachable samples have a configuration
            a = np.where(np.asarray(s.next_valid, dtype=bool), a, 0.0)
        if a.dtype != np.bool_ and not np.all(np.isfinite(a)):
            raise IndexInputError(f"steps[{i}].{name}", "contains NaN or inf")
    for name in ("densities", "next_densities"):
        a = np.asarray(getattr(s, name))
        if np.any(a <= 0.0):
            raise IndexInputError(f"steps[{i}].{name}", "densities must be > 0")
    if not np.all(np.isfinite(J[np.asarray(s.valid, dtype=bool)])):
        raise IndexInputError(f"steps[{i}].jacobians", "contains NaN or inf at a reachable sample")
    return C, M, N


def _check_options(steps: Sequence[DexterityStep], psi_ref: float, sigma_threshold: float) -> int:
    if len(steps) == 0:
        raise IndexInputError("steps", "need at least one horizon step (k ≥ 1)")
    if not (math.isfinite(psi_ref) and psi_ref > 0.0):
        raise IndexInputError("psi_ref", f"must be > 0, got {psi_ref}")
    if not (math.isfinite(sigma_threshold) and sigma_threshold >= 0.0):
        raise IndexInputError("sigma_threshold", f"must be ≥ 0, got {sigma_threshold}")
    Cs = {_check_step(i, s)[0] for i, s in enumerate(steps)}
    if len(Cs) != 1:
        raise IndexInputError("steps", f"every step needs the same candidate count C, got {sorted(Cs)}")
    return Cs.pop()


def _motion(
    positions: Array,
    quaternions: Array,
    next_positions: Array,
    next_quaternions: Array,
    L: float,
    translation_only: bool,
) -> Array:
    """(…, 6) or (…, 3) motion (Δp, L·Δθ) from source to target poses (broadcast), Δθ in the world."""
    dp = next_positions - positions
    if translation_only:
        return dp
    dtheta = quat_log(quat_multiply(next_quaternions, quat_conjugate(quaternions)))  # q_t ⊗ q_s⁻¹, world frame
    return np.concatenate([dp, L * dtheta], axis=-1)


def dexterity_index(
    steps: Sequence[DexterityStep],
    *,
    L: float,
    psi_ref: float,
    sigma_threshold: float,
    translation_only: bool = False,
    weights: HorizonWeights = "inverse_step",
) -> DexterityResult:
    """Predictive dexterity Φ (Eqs. 3–8) of C candidates, batched: one SVD per source sample, no Python loop
    over candidates or samples.

    Args:
        steps: k :class:`DexterityStep`, i = 0..k−1 (step 0 has M_0 = 1, the current pose).
        L: characteristic length [m] scaling the ω rows.
        psi_ref: ψ_ref [m/s per rad/s] (:func:`psi_reference_from_jacobians`).
        sigma_threshold: singularity guard [m/s per rad/s].
        translation_only: use the 3-D translational ellipsoid.
        weights: ``inverse_step``, ``deviation`` or ``inverse_deviation`` horizon weights ω_i.
    """
    C = _check_options(steps, psi_ref, sigma_threshold)
    k = len(steps)
    raw = np.zeros((C, k))
    singular = np.zeros(C, dtype=bool)
    sigma_seen = np.full(C, np.inf)
    for i, s in enumerate(steps):  # k ≈ 5 iterations; everything inside is batched over (C, M, N)
        valid = np.asarray(s.valid, dtype=bool)
        # unreachable samples have no configuration (their Jacobians may be NaN): zero them, they are masked
        J = np.where(valid[..., None, None], np.asarray(s.jacobians, dtype=np.float64), 0.0)
        Js = scaled_jacobian(J, L, translation_only=translation_only)  # (C, M, m, 6)
        U, sigma, _ = np.linalg.svd(Js, full_matrices=False)  # (C, M, m, m), (C, M, m)
        next_valid = np.asarray(s.next_valid, dtype=bool)
        v = _motion(
            np.asarray(s.positions)[:, None, :],
            np.asarray(s.quaternions)[:, None, :],
            np.asarray(s.next_positions)[None, :, :],
            np.asarray(s.next_quaternions)[None, :, :],
            L,
            translation_only,
        )  # (M, N, m)
        norm = np.linalg.norm(v, axis=-1, keepdims=True)
        moving = norm[..., 0] > _ZERO_MOTION  # (M, N)
        u = np.where(moving[..., None], v / np.maximum(norm, _ZERO_MOTION), 0.0)
        # Eq. (4) for every (candidate, source m, target k): (C, M, N)
        psi = directional_manipulability_svd(U[:, :, None], sigma[:, :, None], u[None])
        psi = np.where(moving[None], psi, sigma[:, :, None, -1])
        psi = np.where(next_valid[:, None, :], psi, 0.0)  # unreachable target: ψ = 0
        P_next = np.asarray(s.next_densities, dtype=np.float64)
        phi = psi @ P_next / np.sum(P_next)  # Eqs. (5)–(6), (C, M)
        phi = np.where(valid, phi, 0.0)  # unreachable source: φ = 0
        P_cur = np.asarray(s.densities, dtype=np.float64)
        raw[:, i] = phi @ P_cur / np.sum(P_cur)  # Eqs. (7)–(8), (C,)
        # singularity guard over reachable source and target samples inside the guard's core
        smin_cur = np.where(valid, sigma[..., -1], np.inf)
        smin_next = np.where(next_valid, np.asarray(s.next_sigma_min, dtype=np.float64), np.inf)
        smin = np.minimum(smin_cur.min(axis=1), smin_next.min(axis=1))
        sigma_seen = np.minimum(sigma_seen, smin)
        g_cur = np.ones(valid.shape[1], dtype=bool) if s.guard is None else np.asarray(s.guard, dtype=bool)
        g_next = (
            np.ones(next_valid.shape[1], dtype=bool)
            if s.next_guard is None
            else np.asarray(s.next_guard, dtype=bool)
        )
        smin_g = np.minimum(
            np.where(g_cur[None], smin_cur, np.inf).min(axis=1),
            np.where(g_next[None], smin_next, np.inf).min(axis=1),
        )
        singular |= smin_g < sigma_threshold
    omega = horizon_weights(
        np.stack([np.asarray(s.next_std, dtype=np.float64) for s in steps]),
        L=L,
        mode=weights,
        translation_only=translation_only,
    )
    normalised = np.clip(raw / psi_ref, 0.0, 1.0)
    Phi = np.clip(np.prod(normalised ** omega[None, :], axis=1), 0.0, 1.0)
    Phi = np.where(singular, 0.0, Phi)
    unreachable_now = np.asarray(~np.asarray(steps[0].valid, dtype=bool).any(axis=1), dtype=bool)
    return DexterityResult(
        Phi=Phi,
        Phi_steps=normalised,
        Phi_steps_raw=raw,
        weights=omega,
        singular=singular,
        unreachable_now=unreachable_now,
        sigma_min=sigma_seen,
    )


def dexterity_index_reference(
    steps: Sequence[DexterityStep],
    *,
    L: float,
    psi_ref: float,
    sigma_threshold: float,
    translation_only: bool = False,
    weights: HorizonWeights = "inverse_step",
) -> DexterityResult:
    """The same equations as :func:`dexterity_index`, one sample at a time in plain Python loops.

    ψ is computed here as ``1/‖J⁺u‖`` with numpy's pseudo-inverse, independently of the SVD path; tests and
    ``benchmarks/bench_indices.py`` compare the two.
    """
    C = _check_options(steps, psi_ref, sigma_threshold)
    k = len(steps)
    scale = np.diag([1.0, 1.0, 1.0, L, L, L])
    raw = np.zeros((C, k))
    singular = np.zeros(C, dtype=bool)
    sigma_seen = np.full(C, np.inf)
    for c in range(C):
        for i, s in enumerate(steps):
            P_cur = np.asarray(s.densities, dtype=np.float64)
            P_next = np.asarray(s.next_densities, dtype=np.float64)
            num_i = 0.0
            for m in range(P_cur.shape[0]):
                if not s.valid[c, m]:
                    continue  # φ = 0
                J = np.asarray(s.jacobians[c, m], dtype=np.float64)
                Js = J[:3] if translation_only else scale @ J
                smin = float(np.linalg.svd(Js, compute_uv=False)[-1])
                sigma_seen[c] = min(sigma_seen[c], smin)
                if s.guard is None or bool(s.guard[m]):
                    singular[c] |= smin < sigma_threshold
                J_pinv = np.linalg.pinv(Js, rcond=0.0)
                num_m = 0.0
                for n in range(P_next.shape[0]):
                    if not s.next_valid[c, n]:
                        continue  # ψ = 0
                    v = _motion(
                        np.asarray(s.positions[m]),
                        np.asarray(s.quaternions[m]),
                        np.asarray(s.next_positions[n]),
                        np.asarray(s.next_quaternions[n]),
                        L,
                        translation_only,
                    )
                    norm = float(np.linalg.norm(v))
                    if norm <= _ZERO_MOTION:
                        psi = smin
                    else:
                        inv_norm = float(np.linalg.norm(J_pinv @ (v / norm)))
                        psi = 1.0 / inv_norm if inv_norm > 0.0 and math.isfinite(inv_norm) else 0.0
                    num_m += psi * float(P_next[n])
                phi_m = num_m / float(np.sum(P_next))
                num_i += phi_m * float(P_cur[m])
            raw[c, i] = num_i / float(np.sum(P_cur))
            for n in range(P_next.shape[0]):
                if s.next_valid[c, n]:
                    sm = float(s.next_sigma_min[c, n])
                    sigma_seen[c] = min(sigma_seen[c], sm)
                    if s.next_guard is None or bool(s.next_guard[n]):
                        singular[c] |= sm < sigma_threshold
    omega = horizon_weights(
        np.stack([np.asarray(s.next_std, dtype=np.float64) for s in steps]),
        L=L,
        mode=weights,
        translation_only=translation_only,
    )
    normalised = np.clip(raw / psi_ref, 0.0, 1.0)
    Phi = np.zeros(C)
    for c in range(C):
        prod = 1.0
        for i in range(k):
            prod *= float(normalised[c, i]) ** float(omega[i])
        Phi[c] = 0.0 if singular[c] else min(max(prod, 0.0), 1.0)
    unreachable_now = np.array([not any(bool(x) for x in steps[0].valid[c]) for c in range(C)], dtype=bool)
    return DexterityResult(
        Phi=Phi,
        Phi_steps=normalised,
        Phi_steps_raw=raw,
        weights=omega,
        singular=singular,
        unreachable_now=unreachable_now,
        sigma_min=sigma_seen,
    )


def dexterity_index_stacked(
    *,
    src_U: Array,
    src_sigma: Array,
    src_valid: BoolArray,
    src_densities: Array,
    u: Array,
    moving: BoolArray,
    next_valid: BoolArray,
    next_sigma_min: Array,
    next_densities: Array,
    next_std: Array,
    L: float,
    psi_ref: float | Array,
    sigma_threshold: float,
    translation_only: bool = False,
    weights: HorizonWeights = "inverse_step",
    src_guard: BoolArray | None = None,
    next_guard: BoolArray | None = None,
) -> DexterityResult:
    """:func:`dexterity_index` with every step stacked on one axis, from SVD factors the caller already has.

    No input validation (the caller built the arrays): one compiled pass over (candidate, step, source, target)
    (:func:`robots.indices.dexterity_kernel.dexterity_kernel`, every source from its SVD factors; the per-cycle
    evaluator calls the same kernel with Cholesky factors, :mod:`robots.indices.gram_factors`), the SVD of a
    step's targets reusable as the next step's sources (M = N). Steps with fewer sources (step 0 has one, the
    current pose) are padded with ``src_valid`` False and density 0, which adds exact zeros to Eqs. (7)–(8).

    Args:
        src_U, src_sigma: (C, k, M, m, m) and (C, k, M, m): SVD ``J_s = U·diag(σ)·Vᵀ`` of the scaled
            Jacobian at each source sample (any finite values where ``src_valid`` is False).
        src_valid: (C, k, M) bool; src_densities: (k, M) P(p_{i,m}) ≥ 0, each step's sum > 0.
        u, moving: (k, M, N, m), (k, M, N) from :func:`step_directions`.
        next_valid, next_sigma_min: (C, k, N): IK solution and σ_min at each target sample.
        next_densities: (k, N) > 0; next_std: (k, 6) d_{i+1}.
        psi_ref: ψ_ref, a float or one per candidate (C,) [m/s per rad/s].
        src_guard, next_guard: (k, M) and (k, N) bool, the samples inside the singularity guard's core
            (:func:`guard_core`; step 0's single source in it); None: every sample.
    """
    C, k, M = src_valid.shape
    m = src_sigma.shape[-1]
    omega = horizon_weights(next_std, L=L, mode=weights, translation_only=translation_only)
    ref = as_kernel_array(np.broadcast_to(np.asarray(psi_ref, dtype=np.float64).reshape(-1), (C,)))
    rows = np.arange(C * k * M, dtype=np.int64)
    src_smin = src_sigma[..., -1]  # (C, k, M)
    raw, normalised = np.empty((C, k)), np.empty((C, k))
    Phi, singular = np.empty(C), np.empty(C, dtype=bool)
    dexterity_kernel(  # every source on the SVD route (the factors the caller has)
        np.zeros((1, 6, 6)),
        rows,
        as_kernel_array(src_U).reshape(-1, m, m),
        as_kernel_array(src_sigma).reshape(-1, m),
        as_kernel_bools(src_smin < sigma_threshold).reshape(-1),
        np.where(src_valid, rows.reshape(C, k, M), -1),
        as_kernel_bools(next_valid),
        as_kernel_bools(next_valid & (next_sigma_min < sigma_threshold)),
        as_kernel_array(u),
        as_kernel_bools(moving),
        as_kernel_array(src_densities),
        as_kernel_array(next_densities),
        _guard_mask(src_guard, (k, M)),
        _guard_mask(next_guard, next_densities.shape),
        ref,
        omega,
        raw,
        normalised,
        Phi,
        singular,
    )
    smin_cur = np.where(src_valid, src_smin, np.inf).min(axis=2)  # (C, k)
    smin_next = np.where(next_valid, next_sigma_min, np.inf).min(axis=2)
    return DexterityResult(
        Phi=Phi,
        Phi_steps=normalised,
        Phi_steps_raw=raw,
        weights=omega,
        singular=singular,
        unreachable_now=np.asarray(~src_valid[:, 0].any(axis=1), dtype=bool),
        sigma_min=np.minimum(smin_cur, smin_next).min(axis=1),
    )


def _guard_mask(guard: BoolArray | None, shape: tuple[int, ...]) -> BoolArray:
    """The guard's core as a C-contiguous bool array (every sample when None)."""
    if guard is None:
        return np.ones(shape, dtype=bool)
    return as_kernel_bools(guard)
