"""§III-B joint-limit index: Eq. (1) J_eval per joint and point, Eq. (2) the weighted mean over the horizon.

Everything here is batched numpy over leading axes (candidates × grasps × horizon points), so the evaluator
scores e.g. 2 robots × 6 grasps × (k+1) points in one call.

- ``dist(θ) = 2·min(θ − θmin, θmax − θ) / (θmax − θmin)`` ∈ [0, 1]: 1 mid-range, 0 at a limit.
- Eq. (1) ``J_eval(θ) = ((1 − cos(π·dist(θ))) / 2)^(1/b)``, ``b ≥ 1``.
- Predicted points use limits tightened by the joint-space deviation ``d'_t`` (EQUATIONS.md §B, **Choice**:
  shrink, not the printed widen): ``θ'max,t = θmax − d'_t``, ``θ'min,t = θmin + d'_t``.
- Eq. (2) ``J̄_eval = Σ_t w_t·J_eval,t / Σ_t w_t`` with ``w_t = 1/(t+1)``, ``t = 0..k``.
- ``RJ = Π_joints J̄_eval`` ∈ [0, 1].

An empty (tightened) range, a point outside it, or a point without an IK solution (NaN joints) gives
``J_eval = 0``.

:func:`weighted_joint_limit_index_batch` (the evaluator's, every cycle) runs Eqs. (1)–(2) in one compiled
kernel (robots.compiled) after its checks; :func:`joint_limit_evaluation` / :func:`joint_distance` stay in
numpy as the independent reference its test compares against (tests/robots/indices/test_joint_limit_kernel.py).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up
from robots.indices.index_errors import IndexInputError
from robots.kernel_arrays import as_kernel_array

Array = npt.NDArray[np.float64]


class JointLimitInputError(IndexInputError):
    """Bad input to the joint-limit index (shape, b < 1, negative deviation); nothing was computed."""


def _check_b(b: float) -> float:
    if not np.isfinite(b) or b < 1.0:
        raise JointLimitInputError("b", f"b must be a finite number ≥ 1 (Eq. 1), got {b!r}")
    return float(b)


def joint_distance(theta: npt.ArrayLike, lower: npt.ArrayLike, upper: npt.ArrayLike) -> Array:
    """Normalised distance to the nearest limit, ``dist(θ)`` ∈ [0, 1] (§III-B).

    Args:
        theta: joint values (..., n_joints) [rad]; NaN (no IK solution) gives 0.
        lower: lower limits θmin, broadcastable to ``theta`` [rad].
        upper: upper limits θmax, broadcastable to ``theta`` [rad].

    Returns:
        (...) broadcast shape of the inputs: 1 mid-range, 0 at or beyond a limit, 0 for an empty range
        (θmax ≤ θmin).
    """
    th = np.asarray(theta, dtype=np.float64)
    lo = np.asarray(lower, dtype=np.float64)
    up = np.asarray(upper, dtype=np.float64)
    span = up - lo
    margin = np.minimum(th - lo, up - th)  # distance to the nearest limit [rad], < 0 outside
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.where(span > 0.0, 2.0 * margin / np.where(span > 0.0, span, 1.0), 0.0)
    d = np.where(np.isfinite(d), d, 0.0)  # NaN joints (no IK) → 0
    return np.clip(d, 0.0, 1.0)


def joint_limit_evaluation(theta: npt.ArrayLike, lower: npt.ArrayLike, upper: npt.ArrayLike, *, b: float) -> Array:
    """Eq. (1): ``J_eval(θ) = ((1 − cos(π·dist(θ))) / 2)^(1/b)`` ∈ [0, 1], batched over any leading axes.

    Args:
        theta: joint values (..., n_joints) [rad]; NaN gives 0.
        lower, upper: limits broadcastable to ``theta`` [rad]; an empty range gives 0.
        b: shape parameter ≥ 1; larger b flattens J_eval away from the limits (paper's Fig. 4).

    Returns:
        (...) broadcast shape: 1 mid-range, 0 at or beyond a limit.
    """
    inv_b = 1.0 / _check_b(b)
    d = joint_distance(theta, lower, upper)
    base = 0.5 * (1.0 - np.cos(np.pi * d))  # ∈ [0, 1]
    return np.power(np.clip(base, 0.0, 1.0), inv_b)


def horizon_weights(n_points: int) -> Array:
    """Eq. (2) weights ``w_t = 1/(t+1)`` for t = 0..n_points−1, shape (n_points,), not normalised."""
    if n_points < 1:
        raise JointLimitInputError("n_points", f"need at least one point, got {n_points}")
    return 1.0 / (np.arange(n_points, dtype=np.float64) + 1.0)


def weighted_joint_limit_index_batch(
    theta_t: npt.ArrayLike,
    lower: npt.ArrayLike,
    upper: npt.ArrayLike,
    d_prime: npt.ArrayLike,
    *,
    b: float,
) -> tuple[Array, Array]:
    """Eq. (2) and RJ for many candidates at once.

    Args:
        theta_t: (..., k+1, n_joints) joints along the predicted trajectory [rad], t = 0 the current point;
            a NaN row (no IK) scores 0 at that point for every joint.
        lower, upper: (n_joints,) limits θmin, θmax [rad] (or broadcastable to ``theta_t``).
        d_prime: (..., k+1, n_joints) joint-space deviations d'_t ≥ 0 [rad], broadcastable to ``theta_t``;
            the range at point t is tightened to [θmin + d'_t, θmax − d'_t].
        b: Eq. (1) shape parameter ≥ 1.

    Returns:
        ``(J_bar (..., n_joints), RJ (...))``: per-joint weighted mean J̄_eval and their product RJ ∈ [0, 1].
    """
    th = np.asarray(theta_t, dtype=np.float64)
    if th.ndim < 2:
        raise JointLimitInputError("theta_t", f"must be (..., k+1, n_joints), got shape {th.shape}")
    dp = as_kernel_array(d_prime)
    lo = as_kernel_array(lower)
    up = as_kernel_array(upper)
    problem = _input_problem(dp.ravel(), lo.ravel(), up.ravel())
    if problem == 1:
        raise JointLimitInputError("d_prime", "must be finite and ≥ 0 [rad] (a deviation tightens the limits)")
    if problem == 2:
        raise JointLimitInputError("lower/upper", "joint limits must be finite")
    try:
        shape = np.broadcast_shapes(th.shape, dp.shape, lo.shape, up.shape)
    except ValueError as exc:
        raise JointLimitInputError(
            "theta_t",
            f"shapes do not broadcast: theta_t {th.shape}, d_prime {dp.shape}, limits {lo.shape}/{up.shape}",
        ) from exc
    if shape != th.shape:
        raise JointLimitInputError(
            "d_prime", f"it and the limits must broadcast to theta_t {th.shape}, got {shape}"
        )
    inv_b = 1.0 / _check_b(b)
    if th.shape[-2] < 1:
        raise JointLimitInputError("n_points", f"need at least one point, got {th.shape[-2]}")
    K, n_j = th.shape[-2:]
    B = math.prod(th.shape[:-2])
    # tightened limits θ'min,t = θmin + d'_t, θ'max,t = θmax − d'_t (shrink; EQUATIONS.md §B Choice)
    lo_t = lo + dp
    up_t = up - dp
    if lo_t.shape[-2:] == (K, n_j) and lo_t.ndim == 2:  # the same limits for every candidate (the evaluator's)
        lo_t, up_t = as_kernel_array(lo_t).reshape(1, K, n_j), as_kernel_array(up_t).reshape(1, K, n_j)
    else:
        lo_t = as_kernel_array(np.broadcast_to(lo_t, shape)).reshape(B, K, n_j)
        up_t = as_kernel_array(np.broadcast_to(up_t, shape)).reshape(B, K, n_j)
    J_bar, RJ = _weighted_index_kernel(as_kernel_array(th).reshape(B, K, n_j), lo_t, up_t, inv_b)
    return J_bar.reshape(*th.shape[:-2], n_j), RJ.reshape(th.shape[:-2])


@kernel
def _input_problem(dp: Array, lo: Array, up: Array) -> int:
    """0, or 1 (a deviation not finite or < 0) or 2 (a limit not finite), checked in that order."""
    for x in dp:
        if not (math.isfinite(x) and x >= 0.0):
            return 1
    for x in lo:
        if not math.isfinite(x):
            return 2
    for x in up:
        if not math.isfinite(x):
            return 2
    return 0


@kernel
def _weighted_index_kernel(th: Array, lo: Array, up: Array, inv_b: float) -> tuple[Array, Array]:
    """Eqs. (1)–(2) and RJ of B candidates: θ (B, K, J), tightened limits (B, K, J) or (1, K, J) (shared), 1/b →
    J̄ (B, J), RJ (B,). The arithmetic of :func:`joint_limit_evaluation` (a point with a NaN joint scores 0 on
    every joint), the weights w_t = 1/(t+1) of :func:`horizon_weights`."""
    B, K, n_j = th.shape
    w_sum = 0.0
    for t in range(K):
        w_sum += 1.0 / (t + 1.0)
    J_bar = np.zeros((B, n_j))
    RJ = np.empty(B)
    shared = lo.shape[0] == 1
    for c in range(B):
        cl = 0 if shared else c
        for t in range(K):
            no_ik = False
            for j in range(n_j):
                if math.isnan(th[c, t, j]):
                    no_ik = True
            if no_ik:
                continue  # J_eval = 0 on every joint: adds nothing
            w = 1.0 / (t + 1.0)
            for j in range(n_j):
                span = up[cl, t, j] - lo[cl, t, j]
                d = 0.0
                if span > 0.0:
                    d = 2.0 * min(th[c, t, j] - lo[cl, t, j], up[cl, t, j] - th[c, t, j]) / span  # dist(θ)
                    d = min(max(d, 0.0), 1.0) if math.isfinite(d) else 0.0
                base = 0.5 * (1.0 - math.cos(math.pi * d))  # Eq. (1)
                J_bar[c, j] += w * min(max(base, 0.0), 1.0) ** inv_b
        rj = 1.0
        for j in range(n_j):
            J_bar[c, j] /= w_sum  # Eq. (2)
            rj *= J_bar[c, j]
        RJ[c] = rj
    return J_bar, RJ


def weighted_joint_limit_index(
    theta_t: npt.ArrayLike,
    lower: npt.ArrayLike,
    upper: npt.ArrayLike,
    d_prime: npt.ArrayLike,
    *,
    b: float,
) -> tuple[Array, float]:
    """Eq. (2) and RJ for one robot along one predicted trajectory.

    Args:
        theta_t: (k+1, 6) joints at the current and predicted points [rad]; NaN rows where IK failed.
        lower, upper: (6,) joint limits [rad].
        d_prime: (k+1, 6) joint-space deviations d'_t ≥ 0 [rad].
        b: Eq. (1) shape parameter ≥ 1.

    Returns:
        ``(J_bar (6,), RJ)``.
    """
    th = np.asarray(theta_t, dtype=np.float64)
    if th.ndim != 2:
        raise JointLimitInputError("theta_t", f"must be (k+1, n_joints), got shape {th.shape}")
    J_bar, RJ = weighted_joint_limit_index_batch(th, lower, upper, d_prime, b=b)
    return J_bar, float(RJ)


def _warm_up() -> None:
    theta = np.zeros((2, 3, 6))
    theta[1, 1, 2] = np.nan
    weighted_joint_limit_index_batch(theta, -np.ones(6), np.ones(6), np.full((3, 6), 0.01), b=2.0)


register_warm_up(_warm_up)
