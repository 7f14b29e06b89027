"""§III-C, Eqs. (3)–(4): Yoshikawa manipulability and directional manipulability, batched over leading axes.

Jacobians are object Jacobians (…, 6, 6): rows v (linear velocity of the object origin, world-aligned) then ω
(angular velocity, world-aligned), columns the six joints. Rotation rows are scaled by a characteristic length
``L`` [m] so that both halves are in [m/s per rad/s] (EQUATIONS.md, Choice (units)); the translation-only
variant keeps the 3 linear rows (the paper's Fig. 7 is drawn in 3-D).

Everything is computed from the SVD ``J = U·diag(σ)·Vᵀ``: for a full-row-rank ``J`` (m ≤ 6 rows)
``uᵀ(J·Jᵀ)⁻¹u = Σ_i (U_iᵀu)² / σ_i²`` and ``‖J⁺u‖`` is its square root.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robots.indices.index_errors import IndexInputError

Array = npt.NDArray[np.float64]

SIGMA_FLOOR = 1e-9
"""Singular values below this are treated as exactly zero [m/s per rad/s]: no motion along that axis."""
DIRECTION_TOL = 1e-9
"""A unit direction whose component along a zero axis is below this is taken as orthogonal to it [1]."""


def _jacobian(J: npt.ArrayLike, name: str = "J") -> Array:
    A = np.asarray(J, dtype=np.float64)
    if A.ndim < 2 or A.shape[-1] != 6 or A.shape[-2] not in (3, 6):
        raise IndexInputError(name, f"expected shape (..., 6, 6) or (..., 3, 6), got {A.shape}")
    if not np.all(np.isfinite(A)):
        raise IndexInputError(name, "contains NaN or inf")
    return A


def scaled_jacobian(J: npt.ArrayLike, L: float, *, translation_only: bool = False) -> Array:
    """``J_s = diag(I3, L·I3)·J`` (…, 6, 6), or the 3 translation rows (…, 3, 6) when ``translation_only``.

    Args:
        J: (…, 6, 6) object Jacobians, rows v [m/s] then ω [rad/s], per unit joint speed [rad/s].
        L: characteristic length [m] (config ``dexterity.characteristic_length``).
        translation_only: keep only the linear-velocity rows.
    """
    A = _jacobian(J)
    if A.shape[-2] != 6:
        raise IndexInputError("J", f"expected the full (..., 6, 6) object Jacobian, got {A.shape}")
    if not (np.isfinite(L) and L > 0.0):
        raise IndexInputError("L", f"characteristic length must be > 0 [m], got {L}")
    if translation_only:
        return A[..., :3, :].copy()
    out = A.copy()
    out[..., 3:, :] *= L
    return out


def singular_values(J: npt.ArrayLike) -> Array:
    """Singular values (…, m) of (…, m, 6) Jacobians, descending."""
    return np.asarray(np.linalg.svd(_jacobian(J), compute_uv=False), dtype=np.float64)


def manipulability(J: npt.ArrayLike) -> Array:
    """Eq. (3): Yoshikawa's ``w = √det(J·Jᵀ) = Π σ_i``, shape (…,), for J (…, 6, 6) or (…, 3, 6)."""
    return np.asarray(np.prod(singular_values(J), axis=-1), dtype=np.float64)


def directional_manipulability_svd(U: Array, sigma: Array, u: Array) -> Array:
    """ψ_u from the SVD factors: U (…, m, m), σ (…, m), u (…, m) (broadcast); shape (…,).

    ``ψ_u = 1/√(Σ_i c_i²/σ_i²)`` with ``c = Uᵀu``. An axis with σ_i < SIGMA_FLOOR cannot move at all: a
    direction with a component along it (|c_i| > DIRECTION_TOL) gets ψ = 0; one orthogonal to it ignores
    that axis.
    As σ_i → 0 (above the floor) ψ ≈ σ_i/|c_i| → 0 continuously.
    """
    c = np.einsum("...ji,...j->...i", U, u)  # c_i = U_iᵀ u
    return directional_manipulability_components(c, sigma)


def directional_manipulability_components(c: Array, sigma: Array) -> Array:
    """ψ_u of :func:`directional_manipulability_svd` from the components ``c = Uᵀu`` (…, m) and σ (…, m).

    For a caller that has ``c`` from one matrix product over many directions (the per-cycle evaluator).
    """
    dead = sigma < SIGMA_FLOOR
    if not np.any(dead):  # every axis can move (the common case): the same numbers, fewer passes
        q_live = np.sum((c / sigma) ** 2, axis=-1)  # uᵀ(J·Jᵀ)⁻¹u
        return np.where(q_live > 0.0, 1.0 / np.sqrt(np.where(q_live > 0.0, q_live, 1.0)), 0.0)
    blocked = np.any(dead & (np.abs(c) > DIRECTION_TOL), axis=-1)
    safe_sigma = np.where(dead, 1.0, sigma)
    q = np.sum(np.where(dead, 0.0, (c / safe_sigma) ** 2), axis=-1)  # uᵀ(J·Jᵀ)⁻¹u
    psi = np.where(q > 0.0, 1.0 / np.sqrt(np.where(q > 0.0, q, 1.0)), 0.0)
    return np.where(blocked, 0.0, psi)


def directional_manipulability(J: npt.ArrayLike, u: npt.ArrayLike) -> Array:
    """Eq. (4): ``ψ_u = 1/√(uᵀ(J·Jᵀ)⁻¹u) = 1/‖J⁺u‖``, the velocity ellipsoid's radius along ``u``.

    Not the printed ``√(uᵀJ·Jᵀu)`` (the force ellipsoid's reciprocal), which overrates directions between the
    principal axes (EQUATIONS.md §C).

    Args:
        J: (…, m, 6) Jacobians, m = 6 (scaled, see :func:`scaled_jacobian`) or 3 (translation only).
        u: (…, m) unit directions, broadcast against J's leading axes.

    Returns:
        (…,) ψ_u [m/s per rad/s] ≥ 0, finite; 0 for a direction the arm cannot move along.
    """
    A = _jacobian(J)
    d = np.asarray(u, dtype=np.float64)
    m = A.shape[-2]
    if d.ndim < 1 or d.shape[-1] != m:
        raise IndexInputError("u", f"expected shape (..., {m}) to match J {A.shape}, got {d.shape}")
    if not np.all(np.isfinite(d)):
        raise IndexInputError("u", "contains NaN or inf")
    norms = np.linalg.norm(d, axis=-1)
    if np.any(np.abs(norms - 1.0) > 1e-6):
        raise IndexInputError("u", f"directions must be unit vectors, got norms in [{norms.min()}, {norms.max()}]")
    U, sigma, _ = np.linalg.svd(A, full_matrices=False)
    return directional_manipulability_svd(U, sigma, d)


def velocity_ellipsoid(J3: npt.ArrayLike) -> tuple[Array, Array]:
    """The translational velocity ellipsoid of one (3, 6) Jacobian (the linear rows of the object Jacobian).

    Returns:
        axes: (3, 3) columns are the unit principal directions in the world, right-handed.
        radii: (3,) the singular values, descending [m/s per rad/s].
    """
    A = _jacobian(J3, "J3")
    if A.shape != (3, 6):
        raise IndexInputError("J3", f"expected shape (3, 6), got {A.shape}")
    U, sigma, _ = np.linalg.svd(A, full_matrices=False)
    # det U = (u0 × u1)·u2 = ±1 (U orthonormal): a rotation matrix, so the viewer can draw it as a frame
    u = U.tolist()
    det = (
        (u[1][0] * u[2][1] - u[2][0] * u[1][1]) * u[0][2]
        + (u[2][0] * u[0][1] - u[0][0] * u[2][1]) * u[1][2]
        + (u[0][0] * u[1][1] - u[1][0] * u[0][1]) * u[2][2]
    )
    if det < 0.0:
        U[:, 2] *= -1.0
    return U, sigma
