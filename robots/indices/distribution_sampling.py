"""§III-C, Eqs. (5)–(8): deterministic samples that cover a predicted point's distribution Ω(p, d) uniformly.

Ω(p, d) is a 6-D Gaussian around the pose ``p = (position, q)`` with diagonal covariance ``d²``: 3 position
dimensions [m] and 3 orientation dimensions, a world-frame rotation vector [rad] applied on the left of ``q``
(the same world-aligned angular velocity the object Jacobian's ω rows use).

The samples are a low-discrepancy design inside the box ±c·d (EQUATIONS.md §C: "cover it uniformly,
stratified or low-discrepancy; quaternions sampled uniformly", the paper's [11]): the first N points of the
6-D Halton sequence (bases 2, 3, 5, 7, 11, 13, unscrambled), each coordinate replaced by the centre of its
rank's stratum, ``(rank + ½)/N``. So every dimension is an exact Latin hypercube (each of the N strata hit
once, sample mean = p), and the joint layout keeps Halton's spread. Orientations are drawn uniformly in
rotation-vector coordinates inside ±c·d and composed onto the mean quaternion. The same N always gives the
same samples: every cycle sees the same design, so the index does not flicker from sampling noise.

Each sample carries its Gaussian density ``P`` under Ω, the weight of Eqs. (5)–(8), and its pose matrix.

The per-sample arithmetic is one compiled kernel (:func:`_sample_kernel`, robots.compiled: the evaluator
samples k distributions of N points every cycle, a few elements per numpy call); it repeats, element by
element, the formulas of robots.geometry.se3 (``quat_exp``, ``quat_multiply``, ``quat_normalize``,
``pose_matrix``) and of :func:`gaussian_density`, which stays as the independent reference a test compares
the kernel's densities against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up
from robots.indices.index_errors import IndexInputError
from robots.kernel_arrays import as_kernel_array

Array = npt.NDArray[np.float64]

HALTON_BASES = (2, 3, 5, 7, 11, 13)
"""One prime per dimension: x, y, z, rx, ry, rz."""


@dataclass(frozen=True)
class DistributionSamples:
    """N samples of Ω(p, d) (leading axes of the inputs kept in front)."""

    positions: Array
    """(…, N, 3) sample positions in the world [m]."""
    quaternions: Array
    """(…, N, 4) sample orientations, unit wxyz."""
    densities: Array
    """(…, N) Gaussian density P of each sample under Ω [1/(m³·rad³); dimensions with d = 0 left out]."""
    offsets: Array
    """(…, N, 6) the sample's offset from the mean: Δposition [m], world rotation vector [rad]."""
    poses: Array
    """(…, N, 4, 4) ``T_world_object`` of each sample (``pose_matrix(positions, quaternions)``)."""


def _radical_inverse(index: int, base: int) -> float:
    """Van der Corput radical inverse of ``index`` ≥ 1 in ``base``, in (0, 1)."""
    inv, f = 0.0, 1.0 / base
    while index > 0:
        index, digit = divmod(index, base)
        inv += digit * f
        f /= base
    return inv


@lru_cache(maxsize=64)
def _unit_design(n: int) -> Array:
    """(n, 6) design in (0, 1)⁶: Halton points 1..n, each column replaced by its ranks' stratum centres."""
    halton = np.array([[_radical_inverse(i, b) for b in HALTON_BASES] for i in range(1, n + 1)])
    ranks = np.argsort(np.argsort(halton, axis=0, kind="stable"), axis=0, kind="stable")
    design = (ranks + 0.5) / n
    design.setflags(write=False)
    return design


def unit_design(n: int) -> Array:
    """The deterministic (n, 6) design in (0, 1)⁶ (a copy): one point per stratum [j/n, (j+1)/n) a column."""
    if n < 1:
        raise IndexInputError("n", f"need at least one sample, got {n}")
    return _unit_design(int(n)).copy()


def gaussian_density(offsets: npt.ArrayLike, std: npt.ArrayLike) -> Array:
    """Density (…,) of offsets (…, 6) under a zero-mean Gaussian with diagonal std (…, 6) (broadcast).

    A dimension with ``std == 0`` is a point mass every sample sits on: it is left out of the density (the
    same factor for every sample), so the weights of Eqs. (5)–(8) stay finite.
    """
    x = np.asarray(offsets, dtype=np.float64)
    s = np.asarray(std, dtype=np.float64)
    live = s > 0.0
    safe = np.where(live, s, 1.0)
    z2 = np.where(live, (x / safe) ** 2, 0.0)
    log_norm = np.sum(np.where(live, np.log(safe) + 0.5 * math.log(2.0 * math.pi), 0.0), axis=-1)
    return np.exp(-0.5 * np.sum(z2, axis=-1) - log_norm)


def sample_distribution(
    position: npt.ArrayLike,
    quaternion_wxyz: npt.ArrayLike,
    std: npt.ArrayLike,
    n: int,
    *,
    coverage_sigmas: float,
    validate: bool = True,
) -> DistributionSamples:
    """N deterministic samples covering Ω(p, d) within ±c·d per dimension, with their densities.

    Args:
        position: (…, 3) mean position [m].
        quaternion_wxyz: (…, 4) mean orientation.
        std: (…, 6) d: per-dimension standard deviation, 3 position [m] then 3 orientation [rad], ≥ 0.
        n: N, the number of samples (config ``samples_next`` / ``samples_current``).
        coverage_sigmas: c, the half-width of the covered box in standard deviations.

    Returns:
        :class:`DistributionSamples` with shapes (…, N, ·).

    ``validate=False`` skips the input checks, for a caller that built the arrays itself (the per-cycle
    evaluator: the predictor's means and learnt deviations); the numbers are the same.
    """
    p = np.asarray(position, dtype=np.float64)
    q = np.asarray(quaternion_wxyz, dtype=np.float64)
    d = np.asarray(std, dtype=np.float64)
    if validate:
        _check_inputs(p, q, d, coverage_sigmas)
    design = _unit_design(int(n)) if n >= 1 else unit_design(n)  # (N, 6) in (0, 1); unit_design raises
    N = design.shape[0]
    if p.ndim == 2 and p.shape[0] == q.shape[0] == d.shape[0] and q.ndim == d.ndim == 2:  # (B, ·): as is
        return DistributionSamples(
            *_sample_kernel(
                as_kernel_array(p), as_kernel_array(q), as_kernel_array(d), design, float(coverage_sigmas)
            )
        )
    lead = np.broadcast_shapes(p.shape[:-1], q.shape[:-1], d.shape[:-1])
    B = math.prod(lead)
    p2 = as_kernel_array(np.broadcast_to(p, (*lead, 3)).reshape(B, 3))
    q2 = as_kernel_array(np.broadcast_to(q, (*lead, 4)).reshape(B, 4))
    d2 = as_kernel_array(np.broadcast_to(d, (*lead, 6)).reshape(B, 6))
    positions, quaternions, densities, offsets, poses = _sample_kernel(p2, q2, d2, design, float(coverage_sigmas))
    return DistributionSamples(
        positions=positions.reshape(*lead, N, 3),
        quaternions=quaternions.reshape(*lead, N, 4),
        densities=densities.reshape(*lead, N),
        offsets=offsets.reshape(*lead, N, 6),
        poses=poses.reshape(*lead, N, 4, 4),
    )


_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
"""ln √(2π), the per-dimension normalisation of the Gaussian density."""


@kernel
def _sample_kernel(
    p: Array, q: Array, d: Array, design: Array, c: float
) -> tuple[Array, Array, Array, Array, Array]:
    """Samples of B distributions: p (B, 3), q (B, 4), d (B, 6), design (N, 6), c → positions (B, N, 3),
    quaternions (B, N, 4), densities (B, N), offsets (B, N, 6), poses (B, N, 4, 4).

    The operations (and their order) of the numpy formulas: offset = (2·h − 1)·c·d; q_k = exp(r_k) ⊗ q,
    normalised with w ≥ 0 (se3's quat_exp, quat_multiply, quat_normalize); P as :func:`gaussian_density`;
    the pose as se3's pose_matrix (which normalises the quaternion again).
    """
    B = p.shape[0]
    N = design.shape[0]
    positions = np.empty((B, N, 3))
    quaternions = np.empty((B, N, 4))
    densities = np.empty((B, N))
    offsets = np.empty((B, N, 6))
    poses = np.zeros((B, N, 4, 4))
    for b in range(B):
        # the mean orientation, normalised (w ≥ 0)
        qn = math.sqrt(q[b, 0] * q[b, 0] + q[b, 1] * q[b, 1] + q[b, 2] * q[b, 2] + q[b, 3] * q[b, 3])
        bw, bx, by, bz = q[b, 0] / qn, q[b, 1] / qn, q[b, 2] / qn, q[b, 3] / qn
        if bw < 0.0:
            bw, bx, by, bz = -bw, -bx, -by, -bz
        # the density's normalisation over the dimensions with d > 0
        log_norm = 0.0
        for j in range(6):
            log_norm += math.log(d[b, j]) + _LOG_SQRT_2PI if d[b, j] > 0.0 else 0.0
        for k in range(N):
            z2 = 0.0
            for j in range(6):
                o = (2.0 * design[k, j] - 1.0) * c * d[b, j]  # ±c·d
                offsets[b, k, j] = o
                if d[b, j] > 0.0:
                    zj = o / d[b, j]
                    z2 += zj * zj
            densities[b, k] = math.exp(-0.5 * z2 - log_norm)
            for j in range(3):
                positions[b, k, j] = p[b, j] + offsets[b, k, j]
            # exp(r) of the rotation offset r (world frame)
            rx, ry, rz = offsets[b, k, 3], offsets[b, k, 4], offsets[b, k, 5]
            angle = math.sqrt(rx * rx + ry * ry + rz * rz)
            half = 0.5 * angle
            s = math.sin(half) / max(angle, 1e-12) if angle > 1e-9 else 0.5 - angle**2 / 48.0
            aw, ax, ay, az = math.cos(half), rx * s, ry * s, rz * s
            # q_k = exp(r) ⊗ q, normalised with w ≥ 0
            w = aw * bw - ax * bx - ay * by - az * bz
            x = aw * bx + ax * bw + ay * bz - az * by
            y = aw * by - ax * bz + ay * bw + az * bx
            z = aw * bz + ax * by - ay * bx + az * bw
            n = math.sqrt(w * w + x * x + y * y + z * z)
            w, x, y, z = w / n, x / n, y / n, z / n
            if w < 0.0:
                w, x, y, z = -w, -x, -y, -z
            quaternions[b, k, 0] = w
            quaternions[b, k, 1] = x
            quaternions[b, k, 2] = y
            quaternions[b, k, 3] = z
            # pose_matrix: quat_to_matrix normalises once more
            n = math.sqrt(w * w + x * x + y * y + z * z)
            w, x, y, z = w / n, x / n, y / n, z / n
            T = poses[b, k]
            T[0, 0] = 1 - 2 * (y * y + z * z)
            T[0, 1] = 2 * (x * y - w * z)
            T[0, 2] = 2 * (x * z + w * y)
            T[1, 0] = 2 * (x * y + w * z)
            T[1, 1] = 1 - 2 * (x * x + z * z)
            T[1, 2] = 2 * (y * z - w * x)
            T[2, 0] = 2 * (x * z - w * y)
            T[2, 1] = 2 * (y * z + w * x)
            T[2, 2] = 1 - 2 * (x * x + y * y)
            T[0, 3] = positions[b, k, 0]
            T[1, 3] = positions[b, k, 1]
            T[2, 3] = positions[b, k, 2]
            T[3, 3] = 1.0
    return positions, quaternions, densities, offsets, poses


def _check_inputs(p: Array, q: Array, d: Array, coverage_sigmas: float) -> None:
    """The input checks of :func:`sample_distribution` (IndexInputError)."""
    if p.shape[-1:] != (3,) or q.shape[-1:] != (4,) or d.shape[-1:] != (6,):
        raise IndexInputError(
            "position/quaternion_wxyz/std",
            f"expected (..., 3), (..., 4), (..., 6); got {p.shape}, {q.shape}, {d.shape}",
        )
    for name, a in (("position", p), ("quaternion_wxyz", q), ("std", d)):
        if not np.all(np.isfinite(a)):
            raise IndexInputError(name, "contains NaN or inf")
    if np.any(d < 0.0):
        raise IndexInputError("std", f"standard deviations must be ≥ 0, got {d}")
    if np.any(np.linalg.norm(q, axis=-1) < 1e-9):
        raise IndexInputError("quaternion_wxyz", "zero quaternion")
    if not (math.isfinite(coverage_sigmas) and coverage_sigmas > 0.0):
        raise IndexInputError("coverage_sigmas", f"must be > 0, got {coverage_sigmas}")


def _warm_up() -> None:
    sample_distribution(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.full(6, 0.01), 2, coverage_sigmas=2.0)


register_warm_up(_warm_up)
