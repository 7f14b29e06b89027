"""The operator's motion carried past the predictor's horizon: a constant body twist (beyond the paper).

The predictor (§III-A) looks k·T_s ahead (0.72 s by default); a handover needs longer than that. The look-ahead
of :mod:`robots.selection.time_to_trouble` therefore extrapolates the predicted motion as the constant *body*
twist ξ = (v_b, ω_b) that takes the object from the predicted mean at step 0 to the one at step k::

    ξ·Δt = log(T_0⁻¹ · T_k),    T(t) = T_0 · exp(ξ·t)      (SE(3) exponential, body frame)

A constant body twist is exact for the motions an operator holds steady: a turn about an axis through the
object (v_b = 0), a straight carry (ω_b = 0), and an orbit whose orientation turns with it (a screw). An orbit
with the orientation held fixed is carried on along its tangent.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from robots.errors import InvalidInputError
from robots.geometry.se3 import pose_inverse

Array = npt.NDArray[np.float64]

_SMALL_ANGLE_RAD = 1e-6
"""Below this rotation angle the series forms of the SE(3) exp/log are used."""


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


def _left_jacobian(w: Array) -> Array:
    """(3, 3) V(w) with exp([ξ]) = [[exp([w]×), V·v], [0, 1]] (the SE(3) exponential's translation part)."""
    theta = float(np.linalg.norm(w))
    W = _hat(w)
    if theta < _SMALL_ANGLE_RAD:
        return np.eye(3) + 0.5 * W + W @ W / 6.0
    return np.eye(3) + (1.0 - math.cos(theta)) / theta**2 * W + (theta - math.sin(theta)) / theta**3 * W @ W


def body_twist(T_world_a: npt.ArrayLike, T_world_b: npt.ArrayLike, dt_s: float) -> tuple[Array, Array]:
    """The constant body twist taking pose a to pose b in ``dt_s`` [s]: ``(v_b (3,) [m/s], ω_b (3,) [rad/s])``,
    both in a's own frame."""
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise InvalidInputError("dt_s", f"must be a positive time [s], got {dt_s}")
    D = pose_inverse(np.asarray(T_world_a, dtype=np.float64)) @ np.asarray(T_world_b, dtype=np.float64)
    w = _rotation_log(D[:3, :3])
    v = np.linalg.solve(_left_jacobian(w), D[:3, 3])
    return v / dt_s, w / dt_s


def extrapolate_poses(
    T_world_object: npt.ArrayLike, v_body: npt.ArrayLike, w_body: npt.ArrayLike, times_s: npt.ArrayLike
) -> Array:
    """``T_world_object(t) = T_0 · exp(ξ·t)`` (n, 4, 4) at ``times_s`` (n,) [s] from now, for the body twist
    ``v_body`` (3,) [m/s], ``w_body`` (3,) [rad/s] (see module)."""
    T0 = np.asarray(T_world_object, dtype=np.float64)
    v = np.asarray(v_body, dtype=np.float64)
    w = np.asarray(w_body, dtype=np.float64)
    t = np.asarray(times_s, dtype=np.float64).ravel()
    if T0.shape != (4, 4) or v.shape != (3,) or w.shape != (3,) or not np.all(np.isfinite(t)):
        raise InvalidInputError("extrapolate_poses", "expected a (4, 4) pose, (3,) v and ω and finite times")
    out = np.empty((t.size, 4, 4))
    for i, ti in enumerate(t.tolist()):
        E = np.eye(4)
        E[:3, :3] = _rotation_exp(w * ti)
        E[:3, 3] = _left_jacobian(w * ti) @ (v * ti)
        out[i] = T0 @ E
    return out


__all__ = ["body_twist", "extrapolate_poses"]
