"""Closest points between segments, capsules and spheres, batched and broadcast with numpy (§III-D).

The arms' links are capsules: a segment (its axis) swept by a radius. The distance between two capsules is the
distance between their axes minus both radii, so one exact, vectorised segment–segment routine gives every
link–link, link–capsule-obstacle, link–sphere and link–line-of-sight distance of a cycle in a few numpy calls.

Algorithm: Ericson, "Real-Time Collision Detection" (2005), §5.1.9 ``ClosestPtSegmentSegment`` (after Lumelsky
1985), written branch-free, for crossing, skew, parallel and degenerate (zero-length) segments. Parallel
axes (``‖d1 × d2‖² ≈ 0``) take ``s = 0`` and the clamping then finds the right ``t``; near-parallel ones make
the line–line ``s`` ill-conditioned, so the four end point–segment pairs are also tried and the closest of
the five kept: every candidate is a feasible pair, so the result is never below the true distance and is
within ~1e-8·length of it in the worst (near-parallel, interior) case; a segment under 1 nm is a point.

Shapes: segments are (..., 2, 3) start/end points [m]; leading axes broadcast like numpy, so
``segment_distances(A[:, :, None], B[None, None, :])`` gives every pair of (n, c) × (m,) segments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

_DEGENERATE_SQ = 1e-18
"""Squared length [m²] below which a segment is a point (1 nm)."""
_PARALLEL_REL = 1e-20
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


def _dot(u: Array, v: Array) -> Array:
    return np.einsum("...i,...i->...", u, v)


def _clamp01(x: Array) -> Array:
    return np.clip(x, 0.0, 1.0)


def _safe_div(num: Array, den: Array, ok: npt.NDArray[np.bool_]) -> Array:
    """num / den where ``ok``, 0 elsewhere (no warnings for the masked entries)."""
    return np.where(ok, num / np.where(ok, den, 1.0), 0.0)


def _dot3(u: tuple[Array, Array, Array], v: tuple[Array, Array, Array]) -> Array:
    """u·v of vectors given by their components, summed as numpy's einsum sums 3 terms: (x + z) + y."""
    return (u[0] * v[0] + u[2] * v[2]) + u[1] * v[1]


def _parameters_and_points(A: Array, B: Array) -> tuple[Array, Array, list[Array], list[Array]]:
    """``(s, t, point_a, point_b)`` of segments A, B (…, 2, 3) (checked, float64, broadcast); the closest
    points as their 3 coordinate arrays (…).

    The arithmetic of Ericson's routine (module docstring) on per-coordinate arrays: contiguous operands, the
    degenerate/parallel masks applied only when some pair needs them (issue #3: the cost is the call count).
    """
    if A.ndim == 2 and B.ndim == 2:  # one pair: computed as a batch of one (the in-place steps need arrays)
        s, t, point_a, point_b = _parameters_and_points(A[None], B[None])
        return s[0], t[0], [x[0] for x in point_a], [x[0] for x in point_b]
    p1 = (A[..., 0, 0], A[..., 0, 1], A[..., 0, 2])
    p2 = (B[..., 0, 0], B[..., 0, 1], B[..., 0, 2])
    d1 = (A[..., 1, 0] - p1[0], A[..., 1, 1] - p1[1], A[..., 1, 2] - p1[2])  # direction of segment a
    d2 = (B[..., 1, 0] - p2[0], B[..., 1, 1] - p2[1], B[..., 1, 2] - p2[2])  # direction of segment b
    r = (p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2])
    a = _dot3(d1, d1)  # ‖d1‖²
    e = _dot3(d2, d2)  # ‖d2‖²
    f = _dot3(d2, r)
    c = _dot3(d1, r)
    b = _dot3(d1, d2)
    a_pt = a <= _DEGENERATE_SQ  # segment a is a point
    e_pt = e <= _DEGENERATE_SQ  # segment b is a point
    any_a_pt, any_e_pt = bool(np.any(a_pt)), bool(np.any(e_pt))
    a_safe = np.where(a_pt, 1.0, a) if any_a_pt else a
    e_safe = np.where(e_pt, 1.0, e) if any_e_pt else e

    def over_a(num: Array) -> Array:  # num / a, 0 where segment a is a point
        return np.where(a_pt, 0.0, num / a_safe) if any_a_pt else num / a

    def over_e(num: Array) -> Array:  # num / e, 0 where segment b is a point
        return np.where(e_pt, 0.0, num / e_safe) if any_e_pt else num / e

    def clamp01(x: Array) -> Array:  # np.clip(x, 0, 1) in place (x is a fresh temporary)
        return np.minimum(np.maximum(x, 0.0, out=x), 1.0, out=x)

    # a·e − b² = ‖d1 × d2‖² = ‖d1‖²‖d2‖² sin²θ, taken from the cross product: no cancellation near parallel
    cx = d1[1] * d2[2] - d1[2] * d2[1]
    cy = d1[2] * d2[0] - d1[0] * d2[2]
    cz = d1[0] * d2[1] - d1[1] * d2[0]
    denom = _dot3((cx, cy, cz), (cx, cy, cz))
    skew = denom > _PARALLEL_REL * a * e
    ok = skew & ~a_pt & ~e_pt if (any_a_pt or any_e_pt) else skew
    # General case: s minimises the line–line distance (clamped); parallel lines take s = 0.
    num = b * f - c * e
    s = clamp01(num / denom if bool(np.all(ok)) else np.where(ok, num / np.where(ok, denom, 1.0), 0.0))
    # t of the closest point on line b to a(s): t = (b·s + f) / e, then clamp t and recompute s for it.
    t_raw = over_e(b * s + f)
    t = clamp01(t_raw.copy())
    s_for_t = clamp01(over_a(b * t - c))  # s = (b·t − c) / a
    s = np.where((t_raw < 0.0) | (t_raw > 1.0), s_for_t, s)
    # Near-parallel segments make s ill-conditioned; a minimum not inside both segments lies at an end point
    # of one of them, so also try the four end point–segment pairs and keep the closest of the five pairs
    # (all are feasible, so the minimum is never below the true distance; ties keep the earlier pair).
    # Compare ‖r + s·d1 − t·d2‖² from the points themselves: the expanded form s²a + t²e − 2st·b + 2s·c − 2t·f
    # (relative to ‖r‖²) cancels catastrophically for near-collinear pairs far from the origin and could pick a
    # candidate 1e-8 m worse than the best (hypothesis found one sharing an end point). s or t of exactly 0 or
    # 1 adds 0·d or 1·d: the same sums without those products.
    r_d1 = (r[0] + d1[0], r[1] + d1[1], r[2] + d1[2])  # r + 1·d1
    t0 = clamp01(over_e(f.copy()))
    t1 = clamp01(over_e(b + f))
    s0 = clamp01(over_a(-c))
    s1 = clamp01(over_a(b - c))

    def sq_of(x: Array, y: Array, z: Array) -> Array:
        return x * x + y * y + z * z

    best_sq = sq_of(*(r[i] + s * d1[i] - t * d2[i] for i in range(3)))
    s = s.copy() if s.base is not None else s
    for s_k, t_k, sq in (
        (0.0, t0, sq_of(*(r[i] - t0 * d2[i] for i in range(3)))),
        (1.0, t1, sq_of(*(r_d1[i] - t1 * d2[i] for i in range(3)))),
        (s0, 0.0, sq_of(*(r[i] + s0 * d1[i] for i in range(3)))),
        (s1, 1.0, sq_of(*((r[i] + s1 * d1[i]) - d2[i] for i in range(3)))),
    ):
        better = sq < best_sq
        np.copyto(best_sq, sq, where=better)
        np.copyto(s, s_k, where=better)
        np.copyto(t, t_k, where=better)
    point_a = [p1[i] + s * d1[i] for i in range(3)]
    point_b = [p2[i] + t * d2[i] for i in range(3)]
    return s, t, point_a, point_b


def _as_segments(segments_a: npt.ArrayLike, segments_b: npt.ArrayLike) -> tuple[Array, Array]:
    A = np.asarray(segments_a, dtype=np.float64)
    B = np.asarray(segments_b, dtype=np.float64)
    if A.shape[-2:] != (2, 3) or B.shape[-2:] != (2, 3):
        raise ValueError(f"segments must be (..., 2, 3), got {A.shape} and {B.shape}")
    return A, B


def segment_parameters(segments_a: npt.ArrayLike, segments_b: npt.ArrayLike) -> tuple[Array, Array]:
    """Parameters ``(s, t)`` in [0, 1] of the closest points ``a0 + s·(a1 − a0)`` and ``b0 + t·(b1 − b0)``.

    segments_a, segments_b: (..., 2, 3) broadcastable batches [m]. Returns s, t of the broadcast shape (...).
    """
    s, t, _, _ = _parameters_and_points(*_as_segments(segments_a, segments_b))
    return s, t


def segment_distances(segments_a: npt.ArrayLike, segments_b: npt.ArrayLike) -> ClosestPoints:
    """Exact distance [m] and closest points between segments (..., 2, 3) × (..., 2, 3) (broadcast)."""
    _, _, point_a, point_b = _parameters_and_points(*_as_segments(segments_a, segments_b))
    return ClosestPoints(
        distance=_distance_between(point_a, point_b),
        point_a=np.stack(point_a, axis=-1),
        point_b=np.stack(point_b, axis=-1),
    )


def _distance_between(point_a: list[Array], point_b: list[Array]) -> Array:
    """‖a − b‖ of points given by their coordinates (numpy's norm: the sequential sum of 3 squares)."""
    dx, dy, dz = (point_a[i] - point_b[i] for i in range(3))
    return np.asarray(np.sqrt(dx * dx + dy * dy + dz * dz))


def _to_surfaces(axis: ClosestPoints, radius_a: npt.ArrayLike, radius_b: npt.ArrayLike) -> ClosestPoints:
    """Move axis witness points out to the surfaces along the axis-to-axis direction.

    Where the axes touch (distance 0) the direction is undefined and both witnesses stay on the axes.
    """
    ra = np.asarray(radius_a, dtype=np.float64)
    rb = np.asarray(radius_b, dtype=np.float64)
    d = axis.distance
    n = _safe_div(axis.point_b - axis.point_a, d[..., None], (d > 0.0)[..., None])  # unit a → b
    return ClosestPoints(
        distance=d - ra - rb,
        point_a=axis.point_a + ra[..., None] * n,
        point_b=axis.point_b - rb[..., None] * n,
    )


def capsule_distances(
    segments_a: npt.ArrayLike,
    radius_a: npt.ArrayLike,
    segments_b: npt.ArrayLike,
    radius_b: npt.ArrayLike,
) -> ClosestPoints:
    """Capsule–capsule surface distance [m] = axis distance − r_a − r_b (negative: penetration estimate).

    segments_*: (..., 2, 3) capsule axes [m]; radius_*: (...) radii [m], broadcast with the segments' batch.
    """
    return _to_surfaces(segment_distances(segments_a, segments_b), radius_a, radius_b)


def capsule_surface_distances(
    segments_a: npt.ArrayLike,
    radius_a: npt.ArrayLike,
    segments_b: npt.ArrayLike,
    radius_b: npt.ArrayLike,
) -> Array:
    """``capsule_distances(...).distance`` without the witness points: (…) [m], for a caller that needs only
    the distances (the per-cycle evaluator's arm–arm query); the same numbers."""
    _, _, point_a, point_b = _parameters_and_points(*_as_segments(segments_a, segments_b))
    ra = np.asarray(radius_a, dtype=np.float64)
    rb = np.asarray(radius_b, dtype=np.float64)
    return np.asarray(_distance_between(point_a, point_b) - ra - rb)


def point_segment_distances(points: npt.ArrayLike, segments: npt.ArrayLike) -> ClosestPoints:
    """Distance [m] from points (..., 3) to segments (..., 2, 3); ``point_a`` is the point itself."""
    p = np.asarray(points, dtype=np.float64)
    S = np.asarray(segments, dtype=np.float64)
    d = S[..., 1, :] - S[..., 0, :]
    dd = _dot(d, d)
    t = _clamp01(_safe_div(_dot(p - S[..., 0, :], d), dd, dd > _DEGENERATE_SQ))
    on_seg = S[..., 0, :] + t[..., None] * d
    p_b = np.broadcast_to(p, on_seg.shape)
    return ClosestPoints(distance=np.linalg.norm(on_seg - p_b, axis=-1), point_a=np.array(p_b), point_b=on_seg)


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
