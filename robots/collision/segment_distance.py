"""Closest points between segments, capsules and spheres, batched and broadcast, in one compiled kernel (§III-D).

The arms' links are capsules: a segment (its axis) swept by a radius. The distance between two capsules is the
distance between their axes minus both radii, so one exact segment–segment routine gives every link–link,
link–capsule-obstacle, link–sphere and link–line-of-sight distance of a cycle, and every arm–arm distance of
the command guard (there is no second formula).

Algorithm: Ericson, "Real-Time Collision Detection" (2005), §5.1.9 ``ClosestPtSegmentSegment`` (after Lumelsky
1985), for crossing, skew, parallel and degenerate (zero-length) segments. Parallel axes
(``‖d1 × d2‖² ≤ 1e-20·‖d1‖²‖d2‖²``) take ``s = 0`` and the clamping then finds the right ``t``; near-parallel
ones make the line–line ``s`` ill-conditioned, so the four end point–segment pairs are also tried and the
closest of the five kept: every candidate is a feasible pair, so the result is never below the true distance
and is within ~1e-8·length of it in the worst (near-parallel, interior) case; a segment under 1 nm is a point.

Compiled with numba (:mod:`robots.compiled`): :func:`closest_pair` is the formula for one pair, in the
operation order of the numpy code it replaced (so recorded cycles match to the last bits); the kernels loop
it over index arrays (any numpy broadcast) or over every pair of two sets (:func:`capsule_pair_distances`).
The Python wrappers check shapes and broadcast; the kernels trust their inputs.

Shapes: segments are (..., 2, 3) start/end points [m]; leading axes broadcast like numpy, so
``segment_distances(A[:, :, None], B[None, None, :])`` gives every pair of (n, c) × (m,) segments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up
from robots.kernel_arrays import as_kernel_array, as_kernel_indices

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

DEGENERATE_SQ = 1e-18
"""Squared length [m²] below which a segment is a point (1 nm)."""
PARALLEL_REL = 1e-20
"""sin²θ below which two segments are treated as parallel (then the end point candidates decide)."""


@dataclass(frozen=True)
class ClosestPoints:
    """Closest points between two batches of primitives (segments, capsules, spheres)."""

    distance: Array
    """(...) distance [m]; for capsules and spheres the surface distance, negative = penetration depth
    estimate (axis distance minus both radii)."""
    point_a: Array
    """(..., 3) witness point on the first primitive [m] (on its surface for capsules/spheres)."""
    point_b: Array
    """(..., 3) witness point on the second primitive [m]."""


@kernel
def _clamp01(x: float) -> float:
    """x clamped to [0, 1] (NaN stays NaN, as numpy's maximum/minimum)."""
    if x < 0.0:
        return 0.0
    if x > 1.0:
        return 1.0
    return x


@kernel
def _sq(x: float, y: float, z: float) -> float:
    return x * x + y * y + z * z


@kernel
def closest_pair(
    A: Array, i: int, B: Array, j: int
) -> tuple[float, float, float, float, float, float, float, float]:
    """``(s, t, point_a xyz, point_b xyz)`` of segments ``A[i]`` and ``B[j]`` ((2, 3) start/end [m]).

    ``s``, ``t`` in [0, 1]: the closest points are ``a0 + s·(a1 − a0)`` and ``b0 + t·(b1 − b0)``.
    Dot products of three terms are summed as (x + z) + y (numpy's einsum order of the code this replaced).
    """
    p1x, p1y, p1z = A[i, 0, 0], A[i, 0, 1], A[i, 0, 2]
    p2x, p2y, p2z = B[j, 0, 0], B[j, 0, 1], B[j, 0, 2]
    d1x, d1y, d1z = A[i, 1, 0] - p1x, A[i, 1, 1] - p1y, A[i, 1, 2] - p1z  # direction of segment a
    d2x, d2y, d2z = B[j, 1, 0] - p2x, B[j, 1, 1] - p2y, B[j, 1, 2] - p2z  # direction of segment b
    rx, ry, rz = p1x - p2x, p1y - p2y, p1z - p2z
    a = (d1x * d1x + d1z * d1z) + d1y * d1y  # ‖d1‖²
    e = (d2x * d2x + d2z * d2z) + d2y * d2y  # ‖d2‖²
    f = (d2x * rx + d2z * rz) + d2y * ry
    c = (d1x * rx + d1z * rz) + d1y * ry
    b = (d1x * d2x + d1z * d2z) + d1y * d2y
    a_pt = a <= DEGENERATE_SQ  # segment a is a point: every division by a gives 0
    e_pt = e <= DEGENERATE_SQ  # segment b is a point
    # a·e − b² = ‖d1 × d2‖² = ‖d1‖²‖d2‖² sin²θ, taken from the cross product: no cancellation near parallel
    cx = d1y * d2z - d1z * d2y
    cy = d1z * d2x - d1x * d2z
    cz = d1x * d2y - d1y * d2x
    denom = (cx * cx + cz * cz) + cy * cy
    # general case: s minimises the line–line distance (clamped); parallel lines take s = 0
    skew = denom > PARALLEL_REL * a * e and not a_pt and not e_pt
    s = _clamp01((b * f - c * e) / denom) if skew else 0.0
    # t of the closest point on line b to a(s): t = (b·s + f) / e, then clamp t and recompute s for it
    t_raw = 0.0 if e_pt else (b * s + f) / e
    t = _clamp01(t_raw)
    if t_raw < 0.0 or t_raw > 1.0:
        s = _clamp01(0.0 if a_pt else (b * t - c) / a)  # s = (b·t − c) / a
    # Near-parallel segments make s ill-conditioned; a minimum not inside both segments lies at an end point
    # of one of them, so also try the four end point–segment pairs and keep the closest of the five pairs
    # (all are feasible, so the minimum is never below the true distance; ties keep the earlier pair).
    # ‖r + s·d1 − t·d2‖² from the points themselves: the expanded form cancels for near-collinear pairs far
    # from the origin. s or t of exactly 0 or 1 adds 0·d or 1·d: the same sums without those products.
    t0 = _clamp01(0.0 if e_pt else f / e)
    t1 = _clamp01(0.0 if e_pt else (b + f) / e)
    s0 = _clamp01(0.0 if a_pt else -c / a)
    s1 = _clamp01(0.0 if a_pt else (b - c) / a)
    best = _sq((rx + s * d1x) - t * d2x, (ry + s * d1y) - t * d2y, (rz + s * d1z) - t * d2z)
    sq = _sq(rx - t0 * d2x, ry - t0 * d2y, rz - t0 * d2z)
    if sq < best:
        best, s, t = sq, 0.0, t0
    sq = _sq((rx + d1x) - t1 * d2x, (ry + d1y) - t1 * d2y, (rz + d1z) - t1 * d2z)
    if sq < best:
        best, s, t = sq, 1.0, t1
    sq = _sq(rx + s0 * d1x, ry + s0 * d1y, rz + s0 * d1z)
    if sq < best:
        best, s, t = sq, s0, 0.0
    sq = _sq((rx + s1 * d1x) - d2x, (ry + s1 * d1y) - d2y, (rz + s1 * d1z) - d2z)
    if sq < best:
        best, s, t = sq, s1, 1.0
    return s, t, p1x + s * d1x, p1y + s * d1y, p1z + s * d1z, p2x + t * d2x, p2y + t * d2y, p2z + t * d2z


@kernel
def capsule_pair_distance(A: Array, i: int, ra: float, B: Array, j: int, rb: float) -> float:
    """Surface distance [m] of capsules ``(A[i], ra)`` and ``(B[j], rb)``: axis distance − ra − rb."""
    _, _, ax, ay, az, bx, by, bz = closest_pair(A, i, B, j)
    return math.sqrt(_sq(ax - bx, ay - by, az - bz)) - ra - rb


@kernel
def _closest_kernel(
    A: Array,
    B: Array,
    ia: IntArray,
    ib: IntArray,
    ra: Array,
    rb: Array,
    s_out: Array,
    t_out: Array,
    d_out: Array,
    pa_out: Array,
    pb_out: Array,
) -> None:
    """Pair k = (A[ia[k]], B[ib[k]]) with radii ra[k], rb[k]: s, t (N,), surface distance (N,) and witness
    points (N, 3) [m], moved from the axes out to the surfaces along the axis-to-axis direction (left on the
    axes where they touch)."""
    for k in range(ia.shape[0]):
        s, t, ax, ay, az, bx, by, bz = closest_pair(A, ia[k], B, ib[k])
        dx, dy, dz = bx - ax, by - ay, bz - az
        d = math.sqrt(_sq(ax - bx, ay - by, az - bz))
        s_out[k], t_out[k] = s, t
        d_out[k] = d - ra[k] - rb[k]
        if d > 0.0:  # unit a → b
            nx, ny, nz = dx / d, dy / d, dz / d
        else:
            nx, ny, nz = 0.0, 0.0, 0.0
        pa_out[k, 0], pa_out[k, 1], pa_out[k, 2] = ax + ra[k] * nx, ay + ra[k] * ny, az + ra[k] * nz
        pb_out[k, 0], pb_out[k, 1], pb_out[k, 2] = bx - rb[k] * nx, by - rb[k] * ny, bz - rb[k] * nz


@kernel
def _pairs_kernel(A: Array, ra: Array, B: Array, rb: Array, out: Array) -> None:
    """out (ca, cb) = surface distance [m] of every capsule (A[i], ra[i]) and (B[j], rb[j])."""
    for i in range(A.shape[0]):
        for j in range(B.shape[0]):
            out[i, j] = capsule_pair_distance(A, i, ra[i], B, j, rb[j])


@kernel
def _some_pairs_kernel(
    A: Array, ra: Array, B: Array, rb: Array, rows: IntArray, cols: IntArray, out: Array
) -> None:
    """out[rows[k], cols[k]] = surface distance [m] of capsules (A[rows[k]], ra[..]) and (B[cols[k]], rb[..])."""
    for k in range(rows.shape[0]):
        i, j = rows[k], cols[k]
        out[i, j] = capsule_pair_distance(A, i, ra[i], B, j, rb[j])


def _as_segments(segments_a: npt.ArrayLike, segments_b: npt.ArrayLike) -> tuple[Array, Array]:
    A = np.asarray(segments_a, dtype=np.float64)
    B = np.asarray(segments_b, dtype=np.float64)
    if A.shape[-2:] != (2, 3) or B.shape[-2:] != (2, 3):
        raise ValueError(f"segments must be (..., 2, 3), got {A.shape} and {B.shape}")
    return A, B


@dataclass(frozen=True)
class _Closest:
    """Every output of :func:`_closest_kernel`, in the broadcast shape ``(...)``."""

    s: Array
    t: Array
    distance: Array
    point_a: Array
    point_b: Array


def _closest(
    segments_a: npt.ArrayLike,
    segments_b: npt.ArrayLike,
    radius_a: npt.ArrayLike = 0.0,
    radius_b: npt.ArrayLike = 0.0,
) -> _Closest:
    """Checked, broadcast inputs flattened to index arrays, one kernel call, outputs reshaped to (...)."""
    A, B = _as_segments(segments_a, segments_b)
    ra = np.asarray(radius_a, dtype=np.float64)
    rb = np.asarray(radius_b, dtype=np.float64)
    shape = np.broadcast_shapes(A.shape[:-2], B.shape[:-2], ra.shape, rb.shape)
    A_flat = as_kernel_array(A).reshape(-1, 2, 3)
    B_flat = as_kernel_array(B).reshape(-1, 2, 3)
    ia = as_kernel_indices(np.broadcast_to(np.arange(A_flat.shape[0]).reshape(A.shape[:-2]), shape))
    ib = as_kernel_indices(np.broadcast_to(np.arange(B_flat.shape[0]).reshape(B.shape[:-2]), shape))
    ia, ib = ia.reshape(-1), ib.reshape(-1)
    n = ia.shape[0]
    s, t, d = np.empty(n), np.empty(n), np.empty(n)
    pa, pb = np.empty((n, 3)), np.empty((n, 3))
    ra_k = as_kernel_array(np.broadcast_to(ra, shape)).reshape(-1)
    rb_k = as_kernel_array(np.broadcast_to(rb, shape)).reshape(-1)
    _closest_kernel(A_flat, B_flat, ia, ib, ra_k, rb_k, s, t, d, pa, pb)
    return _Closest(
        s=s.reshape(shape),
        t=t.reshape(shape),
        distance=d.reshape(shape),
        point_a=pa.reshape((*shape, 3)),
        point_b=pb.reshape((*shape, 3)),
    )


def segment_parameters(segments_a: npt.ArrayLike, segments_b: npt.ArrayLike) -> tuple[Array, Array]:
    """Parameters ``(s, t)`` in [0, 1] of the closest points ``a0 + s·(a1 − a0)`` and ``b0 + t·(b1 − b0)``.

    segments_a, segments_b: (..., 2, 3) broadcastable batches [m]. Returns s, t of the broadcast shape (...).
    """
    c = _closest(segments_a, segments_b)
    return c.s, c.t


def segment_distances(segments_a: npt.ArrayLike, segments_b: npt.ArrayLike) -> ClosestPoints:
    """Exact distance [m] and closest points between segments (..., 2, 3) × (..., 2, 3) (broadcast)."""
    c = _closest(segments_a, segments_b)
    return ClosestPoints(distance=c.distance, point_a=c.point_a, point_b=c.point_b)


def capsule_distances(
    segments_a: npt.ArrayLike,
    radius_a: npt.ArrayLike,
    segments_b: npt.ArrayLike,
    radius_b: npt.ArrayLike,
) -> ClosestPoints:
    """Capsule–capsule surface distance [m] = axis distance − r_a − r_b (negative: penetration estimate).

    segments_*: (..., 2, 3) capsule axes [m]; radius_*: (...) radii [m], broadcast with the segments' batch.
    Witness points on the surfaces, along the axis-to-axis direction (on the axes where the axes touch).
    """
    c = _closest(segments_a, segments_b, radius_a, radius_b)
    return ClosestPoints(distance=c.distance, point_a=c.point_a, point_b=c.point_b)


def capsule_surface_distances(
    segments_a: npt.ArrayLike,
    radius_a: npt.ArrayLike,
    segments_b: npt.ArrayLike,
    radius_b: npt.ArrayLike,
) -> Array:
    """``capsule_distances(...).distance`` (…) [m], for a caller that needs only the distances."""
    return _closest(segments_a, segments_b, radius_a, radius_b).distance


def capsule_pair_distances(
    segments_a: npt.ArrayLike,
    radii_a: npt.ArrayLike,
    segments_b: npt.ArrayLike,
    radii_b: npt.ArrayLike,
    *,
    pairs: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
) -> Array:
    """Surface distance [m] between every capsule of set A and every capsule of set B (negative: overlap).

    segments_a: (ca, 2, 3) axis end points [m], radii_a: (ca,) [m]; segments_b: (cb, 2, 3), radii_b: (cb,).
    Returns (ca, cb): entry (i, j) is ``capsule_surface_distances(segments_a[i], radii_a[i], segments_b[j],
    radii_b[j])``, to the bit. ``pairs``: (rows (k,), columns (k,)) to measure only those pairs (the same
    bits as measured with all), inf elsewhere.
    """
    A, B = _as_segments(segments_a, segments_b)
    ra = as_kernel_array(radii_a)
    rb = as_kernel_array(radii_b)
    if A.ndim != 3 or B.ndim != 3 or ra.shape != A.shape[:1] or rb.shape != B.shape[:1]:
        raise ValueError(
            f"expected (ca, 2, 3), (ca,), (cb, 2, 3), (cb,); got {A.shape}, {ra.shape}, {B.shape}, {rb.shape}"
        )
    A, B = as_kernel_array(A), as_kernel_array(B)
    if pairs is None:
        out = np.empty((A.shape[0], B.shape[0]))
        _pairs_kernel(A, ra, B, rb, out)
        return out
    rows = as_kernel_indices(pairs[0])
    cols = as_kernel_indices(pairs[1])
    if rows.ndim != 1 or rows.shape != cols.shape:
        raise ValueError(f"pairs must be two (k,) index arrays, got {rows.shape} and {cols.shape}")
    if rows.size and (rows.min() < 0 or rows.max() >= A.shape[0] or cols.min() < 0 or cols.max() >= B.shape[0]):
        raise ValueError(f"pair indices out of range for {A.shape[0]} × {B.shape[0]} capsules")
    out = np.full((A.shape[0], B.shape[0]), np.inf)
    _some_pairs_kernel(A, ra, B, rb, rows, cols, out)
    return out


def point_segment_distances(points: npt.ArrayLike, segments: npt.ArrayLike) -> ClosestPoints:
    """Distance [m] from points (..., 3) to segments (..., 2, 3); ``point_a`` is the point itself.

    The segment–segment kernel with the point as a zero-length segment (it takes s = 0)."""
    p = np.asarray(points, dtype=np.float64)
    if p.shape[-1:] != (3,):
        raise ValueError(f"points must be (..., 3), got {p.shape}")
    return segment_distances(np.stack([p, p], axis=-2), segments)


def capsule_sphere_distances(
    segments: npt.ArrayLike,
    radius: npt.ArrayLike,
    centres: npt.ArrayLike,
    sphere_radius: npt.ArrayLike,
) -> ClosestPoints:
    """Capsule–sphere surface distance [m]; ``point_a`` on the capsule, ``point_b`` on the sphere.

    segments: (..., 2, 3) [m]; radius: (...) [m]; centres: (..., 3) [m]; sphere_radius: (...) [m].
    """
    c = np.asarray(centres, dtype=np.float64)
    sphere_as_segment = np.stack([c, c], axis=-2)
    return capsule_distances(segments, radius, sphere_as_segment, sphere_radius)


def _warm_up() -> None:
    seg = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]])
    capsule_distances(seg, 0.1, seg + 1.0, 0.1)
    capsule_pair_distances(seg, np.array([0.1]), seg + 1.0, np.array([0.1]))
    capsule_pair_distances(seg, np.array([0.1]), seg + 1.0, np.array([0.1]), pairs=(np.zeros(1), np.zeros(1)))


register_warm_up(_warm_up)
