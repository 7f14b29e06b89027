"""§III-C, Eqs. (4)–(8) and the singularity guard, fused in one compiled loop per (candidate, step, source).

The service's form of Φ, which the evaluator calls every cycle: ψ over the N target directions (Eq. 4),
φ (Eqs. 5–6), Φ_{i,i+1} (Eqs. 7–8), the guard and the weighted geometric mean Φ, without the
(C, k, M, N, m) temporaries of a vectorised numpy pass. Its references (batched numpy, plain loops, the
stacked SVD bridge) are in ``tests/reference/dexterity_index_reference.py``.

Each source sample's scaled Jacobian ``J_s`` is given by one of two factorisations (a "row" of a table):

- the inverse ``L⁻¹`` of the Cholesky factor ``J_s·J_sᵀ = L·Lᵀ`` (the common, well-conditioned case):
  ``uᵀ(J_sJ_sᵀ)⁻¹u = ‖L⁻¹u‖²``, one triangular matrix-vector product per direction
  (:mod:`robots.indices.gram_factors`);
- the SVD factors ``U``, ``σ`` (near a singularity, and wherever ψ needs ``σ_min``): ``c = Uᵀu``,
  ``uᵀ(J_sJ_sᵀ)⁻¹u = Σ c_i²/σ_i²`` with the dead-axis rule of
  :func:`robots.indices.manipulability.directional_manipulability_components` (which stays the reference).

Inputs are validated by the callers.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up
from robots.indices.manipulability import DIRECTION_TOL, SIGMA_FLOOR

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


@kernel
def _psi_cholesky(L_inv: Array, u: Array, m: int) -> float:
    """Eq. (4) ``ψ_u = 1/‖L⁻¹u‖`` from ``L⁻¹`` (m, m, lower), ``J_s·J_sᵀ = L·Lᵀ``."""
    q = 0.0
    for a in range(m):
        y = 0.0
        for b in range(a + 1):
            y += L_inv[a, b] * u[b]
        q += y * y
    return 1.0 / np.sqrt(q) if q > 0.0 else 0.0


@kernel
def _psi_svd(U: Array, sigma: Array, u: Array, m: int) -> float:
    """Eq. (4) from the SVD factors, dead axes (σ_i < SIGMA_FLOOR) as in directional_manipulability_components."""
    q = 0.0
    for i in range(m):
        c = 0.0
        for j in range(m):
            c += u[j] * U[j, i]
        if sigma[i] < SIGMA_FLOOR:
            if abs(c) > DIRECTION_TOL:
                return 0.0  # a component along an axis that cannot move
        else:
            r = c / sigma[i]
            q += r * r
    return 1.0 / np.sqrt(q) if q > 0.0 else 0.0


@kernel
def dexterity_kernel(
    chol: Array,
    svd_slot: IntArray,
    U_svd: Array,
    s_svd: Array,
    below: BoolArray,
    src_row: IntArray,
    tgt_ok: BoolArray,
    tgt_below: BoolArray,
    u: Array,
    moving: BoolArray,
    src_densities: Array,
    tgt_densities: Array,
    src_guard: BoolArray,
    tgt_guard: BoolArray,
    psi_ref: Array,
    omega: Array,
    raw: Array,
    normalised: Array,
    Phi: Array,
    singular: BoolArray,
) -> None:
    """Φ of C candidates over k steps, in place (``raw``, ``normalised`` (C, k), ``Phi``, ``singular`` (C,)).

    Args:
        chol: (r, 6, 6) ``L⁻¹`` of each row's J_s·J_sᵀ = L·Lᵀ (rows with ``svd_slot`` < 0).
        svd_slot: (r,) the row's SVD factors in ``U_svd`` (s, m, m), ``s_svd`` (s, m) (σ descending), or −1.
        below: (r,) the row's σ_min < σ_threshold.
        src_row: (C, k, M) each source sample's row, −1 where unreachable (or padding).
        tgt_ok, tgt_below: (C, k, N) the target has an IK solution; its σ_min < σ_threshold.
        u, moving: (k, M, N, m), (k, M, N) unit motions source → target (Eq. 4); a row with a non-moving
            target needs its σ_min, so it must have SVD factors.
        src_densities: (k, M) ≥ 0 (each step's sum > 0); tgt_densities: (k, N) > 0.
        src_guard, tgt_guard: (k, M), (k, N) the samples inside the guard's core.
        psi_ref: (C,) ψ_ref per candidate; omega: (k,) ω_i.
    """
    C, k, M = src_row.shape
    N = tgt_ok.shape[2]
    m = u.shape[3]
    for c in range(C):
        sing = False
        prod = 1.0
        for i in range(k):
            sum_next = 0.0
            for n in range(N):
                sum_next += tgt_densities[i, n]
                if tgt_ok[c, i, n] and tgt_guard[i, n] and tgt_below[c, i, n]:
                    sing = True
            sum_src = 0.0
            num = 0.0
            for s in range(M):
                sum_src += src_densities[i, s]
                r = src_row[c, i, s]
                if r < 0:
                    continue  # unreachable source: φ = 0 (its density stays in the denominator)
                if src_guard[i, s] and below[r]:
                    sing = True
                slot = svd_slot[r]
                acc = 0.0
                for n in range(N):
                    if not tgt_ok[c, i, n]:
                        continue  # unreachable target: ψ = 0
                    if not moving[i, s, n]:
                        if slot < 0:
                            raise ValueError("a source with a non-moving target needs its SVD factors")
                        psi = s_svd[slot, m - 1]  # no direction: the worst one, σ_min
                    elif slot < 0:
                        psi = _psi_cholesky(chol[r], u[i, s, n], m)
                    else:
                        psi = _psi_svd(U_svd[slot], s_svd[slot], u[i, s, n], m)
                    acc += psi * tgt_densities[i, n]
                num += (acc / sum_next) * src_densities[i, s]  # Eqs. (5)–(6) φ, weighted for Eq. (7)
            raw[c, i] = num / sum_src  # Eq. (8)
            x = raw[c, i] / psi_ref[c]
            x = min(max(x, 0.0), 1.0)
            normalised[c, i] = x
            prod *= x ** omega[i]
        singular[c] = sing
        Phi[c] = 0.0 if sing else min(max(prod, 0.0), 1.0)


def _warm_up() -> None:
    C, k, M, N, m, r = 1, 1, 1, 2, 6, 2
    chol = np.broadcast_to(np.eye(6), (r, 6, 6)).copy()
    u = np.zeros((k, M, N, m))
    u[..., 0] = 1.0
    moving = np.ones((k, M, N), dtype=bool)
    moving[0, 0, 1] = False
    out = (np.empty((C, k)), np.empty((C, k)), np.empty(C), np.empty(C, dtype=bool))
    for slot in (np.array([-1, 0]), np.array([0, -1])):
        dexterity_kernel(
            chol,
            slot.astype(np.int64),
            np.eye(m)[None].copy(),
            np.ones((1, m)),
            np.zeros(r, dtype=bool),
            np.array([[[1 - int(slot[1] < 0)]]], dtype=np.int64),
            np.ones((C, k, N), dtype=bool),
            np.zeros((C, k, N), dtype=bool),
            u,
            moving,
            np.ones((k, M)),
            np.ones((k, N)),
            np.ones((k, M), dtype=bool),
            np.ones((k, N), dtype=bool),
            np.ones(C),
            np.ones(k),
            *out,
        )


register_warm_up(_warm_up)
