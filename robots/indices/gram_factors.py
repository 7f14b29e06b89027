"""§III-C, Eq. (4): what ψ_u needs of each scaled Jacobian, factorised once per configuration.

``ψ_u = 1/√(uᵀ(J_s·J_sᵀ)⁻¹u)`` with ``J_s = diag(I3, L·I3)·J`` (EQUATIONS.md, Choice (units)). For a
well-conditioned ``J_s`` the Cholesky factor ``J_s·J_sᵀ = L·Lᵀ`` gives it as ``uᵀ(J_sJ_sᵀ)⁻¹u = ‖L⁻¹u‖²``,
one triangular matrix-vector product per direction with ``L⁻¹`` formed once per configuration, and the
singularity guard's ``σ_min < σ_threshold`` is decided without any eigenvalue: it holds iff
``J_s·J_sᵀ − σ_threshold²·I`` is not positive definite (its Cholesky fails). The factors cost well under
1 µs per 6×6 in a compiled loop, against ~3.5 µs for LAPACK's ``eigh``.

Near a singularity (and wherever a caller needs ``σ_min`` itself) the SVD is used instead, as
``directional_manipulability`` does: the configurations whose Gram matrix may have
``λ_min/λ_max ≤ 1e-6`` (cond(J_s) ≥ 1e3), i.e. those with ``1/(tr(A)·tr(A⁻¹)) ≤ 1e-6`` (a lower bound of
λ_min/λ_max, within a factor m² of it, so every matrix past the cut-off is caught), and those whose Cholesky
fails. There the dead-axis rule of Eq. (4) applies (σ_i < SIGMA_FLOOR).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up
from robots.kernel_arrays import as_kernel_array, as_kernel_bools

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

SVD_RATIO = 1e-6
"""λ_min/λ_max of J_s·J_sᵀ (its lower bound) at or below which a configuration gets the SVD [1]."""


@kernel
def _cholesky(A: Array, m: int, Lc: Array, inv_diag: Array) -> bool:
    """Lower Cholesky factor of the SPD ``A`` (m, m) into ``Lc``, 1/diag into ``inv_diag``; False if not PD."""
    for a in range(m):
        for b in range(a + 1):
            acc = A[a, b]
            for t in range(b):
                acc -= Lc[a, t] * Lc[b, t]
            if a == b:
                if not acc > 0.0:
                    return False
                d = np.sqrt(acc)
                Lc[a, a] = d
                inv_diag[a] = 1.0 / d
            else:
                Lc[a, b] = acc * inv_diag[b]
    return True


@kernel
def gram_factors_kernel(
    J: Array,
    valid: BoolArray,
    L: float,
    m: int,
    threshold_sq: float,
    ratio: float,
    chol: Array,
    inv_diag: Array,
    below: BoolArray,
    needs_svd: BoolArray,
) -> None:
    """Per configuration (``J`` (n, 6, 6), where ``valid``): Cholesky of J_s·J_sᵀ (m = 6, or 3 for the linear
    rows), the guard's ``σ_min < σ_threshold``, and whether it needs the SVD (see the module); in place."""
    n = J.shape[0]
    A = np.empty((6, 6))
    Ls = np.empty((6, 6))
    di = np.empty(6)
    for s in range(n):
        below[s] = False
        needs_svd[s] = False
        if not valid[s]:
            continue
        for a in range(m):  # A = J_s·J_sᵀ, rows 3..5 scaled by L
            fa = L if a >= 3 else 1.0
            for b in range(a + 1):
                fb = L if b >= 3 else 1.0
                acc = 0.0
                for t in range(6):
                    acc += (fa * J[s, a, t]) * (fb * J[s, b, t])
                A[a, b] = acc
                A[b, a] = acc
        if not _cholesky(A, m, chol[s], inv_diag[s]):
            needs_svd[s] = True
            continue
        # L⁻¹ by forward substitution, column by column (over the Cholesky factor, in place of it) and
        # tr(A⁻¹) = ‖L⁻¹‖_F²; Eq. (4) then needs one triangular matrix-vector product per direction
        tr_inv = 0.0
        for col in range(m):
            for a in range(m):
                if a < col:
                    Ls[a, col] = 0.0
                    continue
                acc = 1.0 if a == col else 0.0
                for b in range(col, a):
                    acc -= chol[s, a, b] * Ls[b, col]
                Ls[a, col] = acc * inv_diag[s, a]
                tr_inv += Ls[a, col] * Ls[a, col]
        for a in range(m):
            for b in range(m):
                chol[s, a, b] = Ls[a, b]
        tr = 0.0
        for a in range(m):
            tr += A[a, a]
        if 1.0 / (tr * tr_inv) <= ratio:
            needs_svd[s] = True
            continue
        for a in range(m):  # σ_min < σ_threshold ⟺ A − σ_threshold²·I not positive definite
            A[a, a] -= threshold_sq
        below[s] = not _cholesky(A, m, Ls, di)


@dataclass(frozen=True)
class GramFactors:
    """What Eq. (4) and the guard need of n scaled Jacobians: a Cholesky factor, or the SVD near singularities."""

    chol: Array
    """(n, 6, 6) ``L⁻¹``, the inverse of the lower Cholesky factor of ``J_s·J_sᵀ = L·Lᵀ`` (top-left m × m,
    lower triangular; any value where ``svd_slot`` ≥ 0 or the configuration is not valid)."""
    inv_diag: Array
    """(n, 6) 1/diag of ``L`` (the diagonal of ``L⁻¹``)."""
    svd_slot: IntArray
    """(n,) the row of ``U``/``sigma`` holding this configuration's SVD, −1 for the Cholesky route."""
    U: Array
    """(s, m, m) left singular vectors of the configurations on the SVD route."""
    sigma: Array
    """(s, m) their singular values, descending [m/s per rad/s]."""
    below: BoolArray
    """(n,) valid and σ_min(J_s) < σ_threshold."""


def scaled_gram_factors(
    J: Array,
    valid: BoolArray,
    *,
    L: float,
    translation_only: bool,
    sigma_threshold: float,
    svd_for: BoolArray | None = None,
) -> GramFactors:
    """:class:`GramFactors` of the scaled Jacobians ``diag(I3, L·I3)·J`` of ``J`` (n, 6, 6) where ``valid`` (n,).

    ``svd_for`` (n,) bool: configurations that must get the SVD anyway (a caller that needs their σ_min, e.g.
    a source with a target at zero distance, scored with σ_min). Inputs are the evaluator's (finite where
    valid); not validated here.
    """
    m = 3 if translation_only else 6
    Jc = as_kernel_array(J)
    ok = as_kernel_bools(valid)
    n = Jc.shape[0]
    chol = np.zeros((n, 6, 6))
    inv_diag = np.zeros((n, 6))
    below = np.empty(n, dtype=np.bool_)
    needs_svd = np.empty(n, dtype=np.bool_)
    gram_factors_kernel(
        Jc, ok, float(L), m, float(sigma_threshold) ** 2, SVD_RATIO, chol, inv_diag, below, needs_svd
    )
    if svd_for is not None:
        needs_svd |= ok & svd_for
    rows = np.flatnonzero(needs_svd)
    svd_slot = np.full(n, -1, dtype=np.int64)
    if rows.size:
        Js = Jc[rows, :m].copy()
        if not translation_only:
            Js[:, 3:] *= L
        U, sigma, _ = np.linalg.svd(Js, full_matrices=False)
        svd_slot[rows] = np.arange(rows.size)
        below[rows] = sigma[:, -1] < sigma_threshold
    else:
        U, sigma = np.zeros((0, m, m)), np.zeros((0, m))
    return GramFactors(
        chol=chol,
        inv_diag=inv_diag,
        svd_slot=svd_slot,
        U=as_kernel_array(U),
        sigma=as_kernel_array(sigma),
        below=below,
    )


def _warm_up() -> None:
    J = np.zeros((2, 6, 6))
    J[0] = np.eye(6)
    scaled_gram_factors(J, np.array([True, True]), L=0.3, translation_only=False, sigma_threshold=0.01)


register_warm_up(_warm_up)
