"""Rigid transforms and unit quaternions, batched with numpy.

Conventions used across the project:

- A pose is a homogeneous matrix ``T_a_b`` of shape (..., 4, 4): the pose of frame ``b`` in frame ``a``
  (it maps points from ``b`` to ``a``): ``p_a = T_a_b @ p_b``.
- Quaternions are unit, ``wxyz`` order, shape (..., 4). (pinocchio's ``coeffs()`` is ``xyzw``: convert.)
- Rotation vectors (axis·angle) [rad], shape (..., 3).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

_EPS = 1e-12


def quat_normalize(q_wxyz: npt.ArrayLike) -> Array:
    """Unit quaternion(s) (..., 4) with w ≥ 0 (one representative of ±q)."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0.0, -q, q)


def quat_multiply(a_wxyz: npt.ArrayLike, b_wxyz: npt.ArrayLike) -> Array:
    """Hamilton product a ⊗ b, broadcast over leading axes."""
    a = np.asarray(a_wxyz, dtype=np.float64)
    b = np.asarray(b_wxyz, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conjugate(q_wxyz: npt.ArrayLike) -> Array:
    """Inverse of a unit quaternion."""
    q = np.array(q_wxyz, dtype=np.float64)
    q[..., 1:] *= -1.0
    return q


def quat_log(q_wxyz: npt.ArrayLike) -> Array:
    """Rotation vector (..., 3) [rad] of unit quaternion(s), short arc (angle ≤ π)."""
    q = quat_normalize(q_wxyz)
    w = np.clip(q[..., 0], -1.0, 1.0)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, w)
    # angle / s → 2 as s → 0 (first-order series), avoids 0/0
    scale = np.where(s > 1e-9, angle / np.maximum(s, _EPS), 2.0)
    return v * scale[..., None]


def quat_exp(rotvec: npt.ArrayLike) -> Array:
    """Unit quaternion(s) (..., 4) of rotation vector(s) (..., 3) [rad]."""
    r = np.asarray(rotvec, dtype=np.float64)
    angle = np.linalg.norm(r, axis=-1)
    half = 0.5 * angle
    # sin(θ/2)/θ → 1/2 as θ → 0
    k = np.where(angle > 1e-9, np.sin(half) / np.maximum(angle, _EPS), 0.5 - angle**2 / 48.0)
    return np.concatenate([np.cos(half)[..., None], r * k[..., None]], axis=-1)


def quat_angle_between(a_wxyz: npt.ArrayLike, b_wxyz: npt.ArrayLike) -> Array:
    """Rotation angle [rad] in [0, π] from a to b."""
    a = quat_normalize(a_wxyz)
    b = quat_normalize(b_wxyz)
    # 2·atan2(‖vec(a⁻¹⊗b)‖, |w(a⁻¹⊗b)|): exact for tiny angles too, where arccos(a·b) rounds to 0
    r = quat_multiply(quat_conjugate(a), b)
    return 2.0 * np.arctan2(np.linalg.norm(r[..., 1:], axis=-1), np.abs(r[..., 0]))


def quat_to_matrix(q_wxyz: npt.ArrayLike) -> Array:
    """Rotation matrix/matrices (..., 3, 3) of unit quaternion(s) (..., 4)."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    R = np.empty((*q.shape[:-1], 3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def matrix_to_quat(R: npt.ArrayLike) -> Array:
    """Unit quaternion(s) (..., 4) wxyz, w ≥ 0, of rotation matrices (..., 3, 3) (Shepperd's method)."""
    M = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = M[..., 0, 0], M[..., 1, 1], M[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack([tr, m00, m11, m22], axis=-1)
    best = np.argmax(cand, axis=-1)
    q = np.empty((*M.shape[:-2], 4))
    # each branch divides by the largest of 4|w|, 4|x|, 4|y|, 4|z|: numerically safe
    s0 = np.sqrt(np.maximum(1.0 + tr, _EPS)) * 2.0
    s1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, _EPS)) * 2.0
    s2 = np.sqrt(np.maximum(1.0 + m11 - m00 - m22, _EPS)) * 2.0
    s3 = np.sqrt(np.maximum(1.0 + m22 - m00 - m11, _EPS)) * 2.0
    b0 = np.stack(
        [0.25 * s0, (M[..., 2, 1] - M[..., 1, 2]) / s0, (M[..., 0, 2] - M[..., 2, 0]) / s0,
         (M[..., 1, 0] - M[..., 0, 1]) / s0], axis=-1)  # fmt: skip
    b1 = np.stack(
        [(M[..., 2, 1] - M[..., 1, 2]) / s1, 0.25 * s1, (M[..., 0, 1] + M[..., 1, 0]) / s1,
         (M[..., 0, 2] + M[..., 2, 0]) / s1], axis=-1)  # fmt: skip
    b2 = np.stack(
        [(M[..., 0, 2] - M[..., 2, 0]) / s2, (M[..., 0, 1] + M[..., 1, 0]) / s2, 0.25 * s2,
         (M[..., 1, 2] + M[..., 2, 1]) / s2], axis=-1)  # fmt: skip
    b3 = np.stack(
        [(M[..., 1, 0] - M[..., 0, 1]) / s3, (M[..., 0, 2] + M[..., 2, 0]) / s3,
         (M[..., 1, 2] + M[..., 2, 1]) / s3, 0.25 * s3], axis=-1)  # fmt: skip
    sel = best[..., None]
    q = np.where(sel == 0, b0, np.where(sel == 1, b1, np.where(sel == 2, b2, b3)))
    return quat_normalize(q)


def pose_matrix(position: npt.ArrayLike, orientation_wxyz: npt.ArrayLike) -> Array:
    """Homogeneous matrix/matrices (..., 4, 4) from position(s) (..., 3) [m] and quaternion(s) (..., 4)."""
    p = np.asarray(position, dtype=np.float64)
    R = quat_to_matrix(orientation_wxyz)
    shape = np.broadcast_shapes(p.shape[:-1], R.shape[:-2])
    T = np.zeros((*shape, 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def pose_to_position_quat(T: npt.ArrayLike) -> tuple[Array, Array]:
    """(position (..., 3) [m], quaternion (..., 4) wxyz) of homogeneous matrices (..., 4, 4)."""
    M = np.asarray(T, dtype=np.float64)
    return M[..., :3, 3].copy(), matrix_to_quat(M[..., :3, :3])


def pose_inverse(T: npt.ArrayLike) -> Array:
    """Inverse of rigid transform(s) (..., 4, 4): T_b_a from T_a_b."""
    M = np.asarray(T, dtype=np.float64)
    R = M[..., :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    out = np.zeros_like(M)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, M[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def translation(x: float, y: float, z: float) -> Array:
    """Pure translation (4, 4) [m]."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def pose_error(T_a: npt.ArrayLike, T_b: npt.ArrayLike) -> tuple[Array, Array]:
    """(position distance [m], rotation angle [rad]) between poses, broadcast over leading axes."""
    A = np.asarray(T_a, dtype=np.float64)
    B = np.asarray(T_b, dtype=np.float64)
    dp = np.linalg.norm(A[..., :3, 3] - B[..., :3, 3], axis=-1)
    R = np.einsum("...ji,...jk->...ik", A[..., :3, :3], B[..., :3, :3])
    c = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    return dp, np.arccos(c)


def poses_differ(T_a: npt.ArrayLike, T_b: npt.ArrayLike, *, tol: float) -> bool:
    """The two poses (4, 4) differ by more than ``tol`` in position [m] or in rotation angle [rad]."""
    dp, dr = pose_error(T_a, T_b)
    return bool(dp > tol or dr > tol)
