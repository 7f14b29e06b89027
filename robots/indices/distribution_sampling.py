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

Each sample carries its Gaussian density ``P`` under Ω, the weight of Eqs. (5)–(8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from robots.geometry.se3 import quat_exp, quat_multiply, quat_normalize
from robots.indices.index_errors import IndexInputError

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
    design = unit_design(n)  # (N, 6) in (0, 1)
    # ±c·d: offset = (2·h − 1)·c·d, broadcast (…, 1, 6) × (N, 6)
    offsets = (2.0 * design - 1.0) * coverage_sigmas * d[..., None, :]
    positions = p[..., None, :] + offsets[..., :3]
    # world-frame perturbation: q_k = exp(r_k) ⊗ q
    quaternions = quat_normalize(quat_multiply(quat_exp(offsets[..., 3:]), quat_normalize(q)[..., None, :]))
    densities = gaussian_density(offsets, d[..., None, :])
    return DistributionSamples(positions=positions, quaternions=quaternions, densities=densities, offsets=offsets)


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
