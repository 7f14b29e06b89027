"""The operator's motion carried past the predictor's horizon (beyond the paper).

The predictor (§III-A) looks k·T_s ahead (0.72 s by default); a handover needs longer than that. The look-ahead
of :mod:`robots.selection.time_to_trouble` therefore extrapolates the predicted means as the simplest motion
that passes through them and that an operator holds steady:

- the orientation turns at the constant world angular velocity that takes the first predicted orientation to the
  last, ``R(t) = exp([ω]× t)·R_0``, ``ω = log(R_k·R_0ᵀ) / (t_k − t_0)``;
- the position moves on the circle through the first, middle and last predicted points, at the angular rate
  that covers their arc in their time (an orbit, with or without the orientation turning along), or on the
  straight line through the first and last when the three are collinear (a carry; a turn in place is a line
  of zero length).

Exact for a turn about an axis, a straight carry and an orbit at constant rate, whichever way the object's
orientation goes meanwhile.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from robots.errors import InvalidInputError

Array = npt.NDArray[np.float64]

_SMALL_ANGLE_RAD = 1e-6
"""Below this rotation angle the series forms of the rotation exp/log are used."""
_COLLINEAR = 1e-3
"""Three points whose triangle is flatter than this (|a×b| / (|a|·|b|), the sine of its angle) are a line."""
MAX_RADIUS_M = 10.0
"""A circle larger than this is taken as the straight line it is near [m]."""


def _hat(w: Array) -> Array:
    """(3, 3) the skew matrix [w]× of a (3,) vector."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _rotation_exp(w: Array) -> Array:
    """(3, 3) Rodrigues: exp([w]×) for a rotation vector w (3,) [rad]."""
    theta = float(np.linalg.norm(w))
    W = _hat(w)
    if theta < _SMALL_ANGLE_RAD:
        return np.eye(3) + W + 0.5 * W @ W
    return np.eye(3) + math.sin(theta) / theta * W + (1.0 - math.cos(theta)) / theta**2 * W @ W


def _cross(a: Array, b: Array) -> Array:
    """a × b of two (3,) vectors (np.cross costs ~15× more for one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _rotations_exp(w: Array, times: Array) -> Array:
    """(n, 3, 3) Rodrigues for the rotation vectors ``w·t`` (w (3,) [rad/s], times (n,) [s]), in one pass."""
    speed = float(np.linalg.norm(w))
    n = times.shape[0]
    if speed * float(np.max(np.abs(times), initial=0.0)) < _SMALL_ANGLE_RAD:
        return np.repeat(np.eye(3)[None], n, axis=0) + (times[:, None, None] * _hat(w))[None].reshape(n, 3, 3)
    K = _hat(w / speed)
    theta = speed * times
    return (
        np.eye(3)[None]
        + np.sin(theta)[:, None, None] * K[None]
        + (1.0 - np.cos(theta))[:, None, None] * (K @ K)[None]
    )


def _rotation_log(R: Array) -> Array:
    """(3,) the rotation vector [rad] of a rotation matrix (angle in [0, π])."""
    c = min(1.0, max(-1.0, 0.5 * (float(np.trace(R)) - 1.0)))
    theta = math.acos(c)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if theta < _SMALL_ANGLE_RAD:
        return 0.5 * axis
    if math.pi - theta < 1e-6:  # near π: the axis from the symmetric part
        M = 0.5 * (R + np.eye(3))
        k = int(np.argmax(np.diag(M)))
        a = M[:, k] / math.sqrt(max(M[k, k], 1e-300))
        return theta * a
    return theta / (2.0 * math.sin(theta)) * axis


def _circle(p0: Array, p1: Array, p2: Array) -> tuple[Array, Array] | None:
    """(centre (3,), unit axis (3,)) of the circle through three points, None when they are (nearly) collinear
    or the circle is larger than :data:`MAX_RADIUS_M`."""
    a, b = p1 - p0, p2 - p0
    w = _cross(a, b)
    ww = float(w @ w)
    if ww <= (_COLLINEAR * float(np.linalg.norm(a)) * float(np.linalg.norm(b))) ** 2 or ww == 0.0:
        return None
    centre = p0 + (float(a @ a) * _cross(b, w) + float(b @ b) * _cross(w, a)) / (2.0 * ww)
    if float(np.linalg.norm(centre - p0)) > MAX_RADIUS_M:
        return None
    return centre, w / math.sqrt(ww)


def extrapolate_motion(
    positions: npt.ArrayLike, orientations: npt.ArrayLike, times_s: npt.ArrayLike, ahead_s: npt.ArrayLike
) -> Array:
    """``T_world_object`` (n, 4, 4) at ``ahead_s`` (n,) [s] after ``times_s[0]`` (see module).

    Args:
        positions: (m, 3) predicted mean positions [m], m ≥ 2, the first one now.
        orientations: (m, 3, 3) their rotation matrices.
        times_s: (m,) their times [s], increasing.
        ahead_s: (n,) times from the first one [s].
    """
    P = np.asarray(positions, dtype=np.float64)
    R = np.asarray(orientations, dtype=np.float64)
    t = np.asarray(times_s, dtype=np.float64).ravel()
    ahead = np.asarray(ahead_s, dtype=np.float64).ravel()
    m = P.shape[0]
    if (
        m < 2
        or P.shape != (m, 3)
        or R.shape != (m, 3, 3)
        or t.shape != (m,)
        or not (np.all(np.isfinite(P)) and np.all(np.isfinite(R)) and np.all(np.isfinite(ahead)))
        or not np.all(np.diff(t) > 0.0)
    ):
        raise InvalidInputError("extrapolate_motion", "expected m ≥ 2 finite poses at increasing times")
    span = float(t[-1] - t[0])
    w = _rotation_log(R[-1] @ R[0].T) / span  # world angular velocity [rad/s]
    circle = _circle(P[0], P[m // 2], P[-1]) if m >= 3 else None
    out = np.zeros((ahead.size, 4, 4))
    out[:, 3, 3] = 1.0
    out[:, :3, :3] = _rotations_exp(w, ahead) @ R[0]
    if circle is not None:
        centre, axis = circle
        r0, r2 = P[0] - centre, P[-1] - centre
        rate = math.atan2(float(_cross(r0, r2) @ axis), float(r0 @ r2)) / span  # [rad/s] about axis
        out[:, :3, 3] = centre + _rotations_exp(axis * rate, ahead) @ r0
    else:
        out[:, :3, 3] = P[0] + np.outer(ahead, (P[-1] - P[0]) / span)
    return out


__all__ = ["MAX_RADIUS_M", "extrapolate_motion"]
