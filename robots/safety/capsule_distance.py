"""Closed-form distance between capsules, batched: the arm-to-arm part of the command guard.

A capsule is a segment ``(a, b)`` swept by a sphere of radius ``r``; the distance between two capsules is the
distance between their axis segments minus both radii (negative: penetration). The segment–segment
distance is the clamped closest-point solution (Ericson, "Real-Time Collision Detection", §5.1.9):

    d1 = b1 − a1,  d2 = b2 − a2,  r = a1 − a2
    s = clamp((b·f − c·e) / (a·e − b²), 0, 1),  t = (b·s + f) / e,  re-clamped, with
    a = d1·d1, e = d2·d2, b = d1·d2, c = d1·r, f = d2·r

The guard needs every capsule pair of two arms with its own margin (two grippers on the shared cube get the
smaller handover margin), which a per-link "nearest obstacle" query cannot give.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

_EPS = 1e-12


def segment_distances(P: npt.ArrayLike, Q: npt.ArrayLike) -> Array:
    """Distance [m] between segments, broadcast over leading axes.

    Args:
        P: (..., 2, 3) start/end points of the first segments [m].
        Q: (..., 2, 3) start/end points of the second segments [m].

    Returns:
        (...,) the smallest distance between a point of P and a point of Q [m].
    """
    P = np.asarray(P, dtype=np.float64)
    Q = np.asarray(Q, dtype=np.float64)
    a1, b1 = P[..., 0, :], P[..., 1, :]
    a2, b2 = Q[..., 0, :], Q[..., 1, :]
    d1 = b1 - a1
    d2 = b2 - a2
    r = a1 - a2
    a = np.sum(d1 * d1, axis=-1)
    e = np.sum(d2 * d2, axis=-1)
    b = np.sum(d1 * d2, axis=-1)
    c = np.sum(d1 * r, axis=-1)
    f = np.sum(d2 * r, axis=-1)
    denom = a * e - b * b
    a_ok = a > _EPS
    e_ok = e > _EPS
    safe_a = np.where(a_ok, a, 1.0)
    safe_e = np.where(e_ok, e, 1.0)
    # general case: closest points of the infinite lines, s clamped (0 when parallel), then t for that s
    s = np.where(denom > _EPS, np.clip((b * f - c * e) / np.where(denom > _EPS, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / safe_e
    # t outside [0, 1]: clamp it and recompute s for the clamped t
    s_low = np.clip(-c / safe_a, 0.0, 1.0)
    s_high = np.clip((b - c) / safe_a, 0.0, 1.0)
    s = np.where(t < 0.0, s_low, np.where(t > 1.0, s_high, s))
    t = np.clip(t, 0.0, 1.0)
    # degenerate segments (points): the second is a point → t = 0; the first is a point → s = 0
    s = np.where(e_ok, s, np.clip(-c / safe_a, 0.0, 1.0))
    t = np.where(e_ok, t, 0.0)
    t = np.where(a_ok, t, np.where(e_ok, np.clip(f / safe_e, 0.0, 1.0), 0.0))
    s = np.where(a_ok, s, 0.0)
    c1 = a1 + d1 * s[..., None]
    c2 = a2 + d2 * t[..., None]
    return np.asarray(np.linalg.norm(c1 - c2, axis=-1), dtype=np.float64)


def capsule_pair_distances(
    segments_a: npt.ArrayLike, radii_a: npt.ArrayLike, segments_b: npt.ArrayLike, radii_b: npt.ArrayLike
) -> Array:
    """Distance [m] between every capsule of set A and every capsule of set B (negative when they overlap).

    Args:
        segments_a: (ca, 2, 3) axis end points [m]; radii_a: (ca,) [m].
        segments_b: (cb, 2, 3); radii_b: (cb,).

    Returns:
        (ca, cb) surface distances [m].
    """
    A = np.asarray(segments_a, dtype=np.float64)
    B = np.asarray(segments_b, dtype=np.float64)
    d = segment_distances(A[:, None, :, :], B[None, :, :, :])
    return np.asarray(d - np.asarray(radii_a)[:, None] - np.asarray(radii_b)[None, :], dtype=np.float64)
