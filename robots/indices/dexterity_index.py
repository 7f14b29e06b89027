"""§III-C, Eqs. (5)–(8): predictive anisotropic dexterity Φ, batched over candidates (robots × grasps).

This module has the pieces around the service's one form of Φ, the compiled loop of
:mod:`robots.indices.dexterity_kernel`: the step directions ``u``, the singularity guard's core, the horizon
weights and ψ_ref. The equations' numpy and plain-loop forms are references under ``tests/reference/``.

For each horizon step i = 0..k−1 the object moves from Ω(p_i, d_i) toward Ω(p_{i+1}, d_{i+1}):

- Eqs. (5)–(6): from one sample ``p_{i,m}`` (its configuration's scaled object Jacobian ``J_s``),
  ``φ_{i,i+1}(p_{i,m}) = Σ_k ψ(u_{m,k})·P_k / Σ_k P_k`` over the N samples ``p_{i+1,k}``, with
  ``u_{m,k}`` the unit ``(Δp, L·Δθ)`` from ``p_{i,m}`` to ``p_{i+1,k}`` (Δθ the world rotation vector),
  ψ Eq. (4).
  Normalised by ``Σ P`` (EQUATIONS.md Choice: the printed ``N·Σ P`` would shrink the index with N).
- Eqs. (7)–(8): ``Φ_{i,i+1} = Σ_m φ_{i,i+1}(p_{i,m})·P_m / Σ_m P_m`` over the M samples of Ω(p_i, d_i)
  (M_0 = 1: the current pose).
- ``Φ = Π_i (Φ_{i,i+1}/ψ_ref)^{ω_i}``, ``Σ ω_i = 1`` (weighted geometric mean), each factor and Φ
  clipped to [0, 1]. With ψ_ref the 95th percentile of σ_max, Φ lives in about [0, 0.3] (the radius along
  the predicted motions, not along the ellipsoid's major axis): ``benchmarks/bench_phi_range.py``.
  ``ω_i ∝ 1/(i+1)`` (``inverse_step``, default, like Eq. (2)), ``∝ ‖d_{i+1}‖`` (``deviation``: the paper's
  literal reading, "proportional to the deviation of their probability distribution": the later, less certain
  steps weigh more) or ``∝ 1/‖d_{i+1}‖`` (``inverse_deviation``: the more certain steps weigh more; not the
  paper's words, kept because earlier versions of this module offered it, mislabelled as the paper's).

Decisions made here:

- A sample with no IK solution is a pose the arm cannot reach: a target sample counts as ψ = 0 in Eq. (5), a
  source sample as φ = 0 in Eq. (7) (its density still in the denominator). An unreachable current pose
  therefore gives Φ = 0.
- Singularity guard: if any reachable sample (source or target, any step) **inside the guard's core** of its
  distribution has ``σ_min(J_s) < σ_threshold``, Φ = 0. The core is the 68.3 % probability region of
  Ω(p, d), the 1σ interval generalised to the D dimensions with d > 0: the samples whose Mahalanobis radius
  ``‖offset/d‖`` is at most ``√χ²_D(0.683)`` (1.00, 1.52, 1.88, 2.17, 2.43, 2.65 for D = 1..6,
  :func:`guard_core`); the current pose (step 0's source) is always in it. **Choice** (EQUATIONS.md: "any
  sample"): the samples cover ±c·d (c = 2 by default) so that Eqs. (5)–(8) see the tails, weighted by their
  density; letting the far corners of the box veto the index as well made the guard fire on poses the
  operator is unlikely to reach. Measured on the pipe orbit (``scripts/simulate_demo.py``): R1 on grasp 3
  over the top had σ_min ≥ 0.041 along all six predicted means while its ±2σ samples of step 5 (±16 mm)
  reached 0.017 < σ_threshold = 0.02, so R1 was reported "singular" 0.6 s before its mean path came near
  the singularity (σ_min 0.006 at step 5, 6.05 s), and the service held during the handover. The tails
  still lower Φ through Eqs. (5)–(8). ``guard_core=None`` (every sample) keeps the paper's literal reading.
- A target sample at zero distance from its source has no direction: it is scored with the worst direction,
  ``σ_min`` (conservative).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up
from robots.indices.index_errors import IndexInputError
from robots.indices.manipulability import scaled_jacobian
from robots.kernel_arrays import as_kernel_array

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
HorizonWeights = Literal["inverse_step", "deviation", "inverse_deviation"]

_ZERO_MOTION = 1e-12
"""A (Δp, L·Δθ) shorter than this [m] has no direction."""

GUARD_PROBABILITY = 0.683
"""Probability mass of Ω inside the singularity guard's core (the 1σ interval's, in any dimension)."""

_CHI2_683 = (1.0, 2.2957, 3.5267, 4.7195, 5.8876, 7.0406)
"""χ²_D quantile at GUARD_PROBABILITY for D = 1..6 (D = 2: −2·ln(1 − 0.683) exactly; the others tabulated)."""


def guard_core(offsets: npt.ArrayLike, std: npt.ArrayLike, *, validate: bool = True) -> BoolArray:
    """(…, N) bool: the samples inside the singularity guard's core of their distribution (see module).

    Args:
        offsets: (…, N, 6) each sample's offset from its mean (Δposition [m], rotation vector [rad]).
        std: (…, 6) the distribution's d (broadcast against the sample axis); dimensions with d = 0 are left
            out (a zero-deviation distribution has every sample at its mean: all in the core).
        validate: False skips the input checks, for a caller that built the arrays itself (the per-cycle
            evaluator: the sampler's offsets and the learnt deviations); the result is the same.
    """
    x = np.asarray(offsets, dtype=np.float64)
    d = np.asarray(std, dtype=np.float64)
    if validate and (
        x.shape[-1:] != (6,)
        or d.shape[-1:] != (6,)
        or not (np.all(np.isfinite(x)) and np.all(np.isfinite(d)) and np.all(d >= 0.0))
    ):
        raise IndexInputError("guard_core", "need (…, N, 6) finite offsets and (…, 6) finite d ≥ 0")
    if x.ndim == 3 and d.ndim == 2 and x.shape[0] == d.shape[0]:  # (B, N, 6) and (B, 6): as they are
        return _guard_core_kernel(as_kernel_array(x), as_kernel_array(d), _CHI2_LIMITS)
    lead = np.broadcast_shapes(x.shape[:-2], d.shape[:-1])
    N = x.shape[-2]
    B = math.prod(lead)
    x2 = as_kernel_array(np.broadcast_to(x, (*lead, N, 6))).reshape(B, N, 6)
    d2 = as_kernel_array(np.broadcast_to(d, (*lead, 6))).reshape(B, 6)
    return _guard_core_kernel(x2, d2, _CHI2_LIMITS).reshape(*lead, N)


_CHI2_LIMITS = np.array(_CHI2_683)
""":data:`_CHI2_683` as an array, for the kernel."""


@kernel
def _guard_core_kernel(x: Array, d: Array, chi2: Array) -> BoolArray:
    """:func:`guard_core` of B distributions: offsets (B, N, 6), d (B, 6) → (B, N).

    ``z² = Σ_{d_j > 0} (x_j/d_j)²`` ≤ ``χ²_D(0.683)·(1 + 1e-12)`` with D the dimensions with d > 0 (all in the
    core when D = 0)."""
    B, N = x.shape[0], x.shape[1]
    out = np.empty((B, N), dtype=np.bool_)
    for b in range(B):
        D = 0
        for j in range(6):
            if d[b, j] > 0.0:
                D += 1
        limit = chi2[min(max(D - 1, 0), 5)] * (1.0 + 1e-12)
        for k in range(N):
            z2 = 0.0
            for j in range(6):
                if d[b, j] > 0.0:
                    zj = x[b, k, j] / d[b, j]
                    z2 += zj * zj
            out[b, k] = D == 0 or z2 <= limit
    return out


def psi_reference(sigma_max_samples: npt.ArrayLike, percentile: float) -> float:
    """ψ_ref [m/s per rad/s]: the ``percentile`` of σ_max over random reachable configurations of the arm."""
    s = np.asarray(sigma_max_samples, dtype=np.float64).ravel()
    if s.size == 0 or not np.all(np.isfinite(s)) or np.any(s < 0.0):
        raise IndexInputError("sigma_max_samples", "need a non-empty array of finite σ_max ≥ 0")
    if not (0.0 < percentile <= 100.0):
        raise IndexInputError("percentile", f"must be in (0, 100], got {percentile}")
    ref = float(np.percentile(s, percentile))
    if ref <= 0.0:
        raise IndexInputError("sigma_max_samples", "ψ_ref is 0: every configuration is singular")
    return ref


def psi_reference_from_jacobians(
    J: npt.ArrayLike, L: float, percentile: float, *, translation_only: bool = False
) -> float:
    """ψ_ref from object Jacobians (n, 6, 6) at random reachable configurations (the caller samples them)."""
    Js = scaled_jacobian(J, L, translation_only=translation_only)
    return psi_reference(np.linalg.svd(Js, compute_uv=False)[..., 0], percentile)


def horizon_weights(
    next_std: npt.ArrayLike, *, L: float, mode: HorizonWeights, translation_only: bool = False
) -> Array:
    """ω_i (k,), Σ ω = 1: ``∝ 1/(i+1)`` (``inverse_step``), ``∝ ‖(d_pos, L·d_rot)‖`` of d_{i+1}
    (``deviation``, the paper's literal reading) or ``∝ 1/‖(d_pos, L·d_rot)‖`` (``inverse_deviation``).

    Args:
        next_std: (k, 6) d_{i+1} of each step's target distribution.

    ``deviation`` with every d_{i+1} = 0 (no spread at all) gives equal weights.
    """
    d = np.asarray(next_std, dtype=np.float64)
    k = d.shape[0]
    if mode == "inverse_step":
        w = 1.0 / (np.arange(k) + 1.0)
    elif mode in ("deviation", "inverse_deviation"):
        dev_sq = np.sum(d[:, :3] ** 2, axis=-1)
        if not translation_only:
            dev_sq = dev_sq + L**2 * np.sum(d[:, 3:] ** 2, axis=-1)
        dev = np.sqrt(dev_sq)  # ‖(d_pos, L·d_rot)‖ of each step's target distribution
        w = 1.0 / np.maximum(dev, 1e-12) if mode == "inverse_deviation" else dev
        if not np.sum(w) > 0.0:  # ``deviation`` with no spread at all
            w = np.ones(k)
    else:
        raise IndexInputError("mode", f"unknown horizon weighting {mode!r}")
    return w / np.sum(w)


def step_directions(
    positions: Array,
    quaternions: Array,
    next_positions: Array,
    next_quaternions: Array,
    *,
    L: float,
    translation_only: bool = False,
) -> tuple[Array, BoolArray]:
    """Unit motions ``u`` of Eq. (4) from every source to every target sample of every step, and which move.

    The sample poses are the object's, so the result is shared by every robot and grasp of a cycle.

    Args:
        positions: (k, M, 3) source samples p_{i,m} [m]; quaternions (k, M, 4) wxyz.
        next_positions: (k, N, 3) target samples p_{i+1,n} [m]; next_quaternions (k, N, 4).

    Returns:
        ``(u (k, M, N, m), moving (k, M, N))``: ``u`` the normalised ``(Δp, L·Δθ)`` (0 where not moving),
        ``moving`` False where the motion is shorter than ``_ZERO_MOTION`` (no direction).
    """
    m = 3 if translation_only else 6
    return _step_directions_kernel(
        as_kernel_array(positions),
        as_kernel_array(quaternions),
        as_kernel_array(next_positions),
        as_kernel_array(next_quaternions),
        float(L),
        m,
    )


@kernel
def _step_directions_kernel(
    positions: Array, quaternions: Array, next_positions: Array, next_quaternions: Array, L: float, m: int
) -> tuple[Array, BoolArray]:
    """:func:`step_directions` compiled (robots.compiled): ``u (k, M, N, m)``, ``moving (k, M, N)``.

    The arithmetic of the reference's ``_motion`` (se3's quat_multiply, quat_log with quat_normalize) and
    numpy's norm, element by element in the same order (``tests/reference/dexterity_index_reference.py``, and
    its test against this one).
    """
    k, M = positions.shape[0], positions.shape[1]
    N = next_positions.shape[1]
    u = np.zeros((k, M, N, m))
    moving = np.zeros((k, M, N), dtype=np.bool_)
    v = np.empty(m)
    for i in range(k):
        for a in range(M):
            sw, sx, sy, sz = (
                quaternions[i, a, 0],
                -quaternions[i, a, 1],
                -quaternions[i, a, 2],
                -quaternions[i, a, 3],
            )  # q_s⁻¹ = conj(q_s)
            for b in range(N):
                for c in range(3):
                    v[c] = next_positions[i, b, c] - positions[i, a, c]
                if m == 6:
                    aw, ax, ay, az = (
                        next_quaternions[i, b, 0],
                        next_quaternions[i, b, 1],
                        next_quaternions[i, b, 2],
                        next_quaternions[i, b, 3],
                    )
                    # Δθ = log(q_t ⊗ q_s⁻¹), world frame
                    w = aw * sw - ax * sx - ay * sy - az * sz
                    x = aw * sx + ax * sw + ay * sz - az * sy
                    y = aw * sy - ax * sz + ay * sw + az * sx
                    z = aw * sz + ax * sy - ay * sx + az * sw
                    n = math.sqrt(w * w + x * x + y * y + z * z)  # quat_normalize, w ≥ 0
                    w, x, y, z = w / n, x / n, y / n, z / n
                    if w < 0.0:
                        w, x, y, z = -w, -x, -y, -z
                    s = math.sqrt(x * x + y * y + z * z)
                    angle = 2.0 * math.atan2(s, min(max(w, -1.0), 1.0))
                    scale = angle / max(s, 1e-12) if s > 1e-9 else 2.0  # angle / s → 2 as s → 0
                    v[3] = L * (x * scale)
                    v[4] = L * (y * scale)
                    v[5] = L * (z * scale)
                sq = v[0] * v[0]
                for c in range(1, m):
                    sq = sq + v[c] * v[c]
                norm = math.sqrt(sq)
                if norm > _ZERO_MOTION:
                    moving[i, a, b] = True
                    safe = max(norm, _ZERO_MOTION)
                    for c in range(m):
                        u[i, a, b, c] = v[c] / safe
    return u, moving


def _warm_up() -> None:
    guard_core(np.zeros((1, 2, 6)), np.full((1, 6), 0.01))
    P = np.zeros((1, 1, 3))
    Q = np.array([[[1.0, 0.0, 0.0, 0.0]]])
    for translation_only in (False, True):
        step_directions(P, Q, P + 0.01, Q, L=0.3, translation_only=translation_only)


register_warm_up(_warm_up)
