"""Compiled twins of two robots.geometry.se3 functions for the selection cycle's few-pose calls.

se3's numpy functions are batched: one pose costs them ~25 numpy calls (``matrix_to_quat`` ~80 µs,
``pose_matrix`` of the k+1 predicted means ~50 µs). These kernels (robots.compiled) repeat their formulas
element by element, in the same order; se3 stays the reference (and the batched path every other module uses),
tests/robots/geometry/test_se3_compiled.py compares the two.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up
from robots.kernel_arrays import as_kernel_array

Array = npt.NDArray[np.float64]

_EPS = 1e-12
"""se3's floor under the square roots of Shepperd's method."""


def matrix_quaternion(R: npt.ArrayLike) -> Array:
    """se3.matrix_to_quat of one rotation matrix (3, 3) (or the top-left block of a pose): (4,) wxyz, w ≥ 0."""
    M = as_kernel_array(R)
    if M.ndim != 2 or M.shape[0] < 3 or M.shape[1] < 3:
        raise ValueError(f"expected a (3, 3) rotation or a (4, 4) pose, got {M.shape}")
    return _matrix_quaternion(M)


def pose_matrices(positions: npt.ArrayLike, quaternions_wxyz: npt.ArrayLike) -> Array:
    """se3.pose_matrix of n poses: positions (n, 3) [m], quaternions (n, 4) wxyz (normalised here) → (n, 4, 4)."""
    p = as_kernel_array(positions)
    q = as_kernel_array(quaternions_wxyz)
    if p.ndim != 2 or p.shape[1] != 3 or q.shape != (p.shape[0], 4):
        raise ValueError(f"expected positions (n, 3) and quaternions (n, 4), got {p.shape}, {q.shape}")
    return _pose_matrices(p, q)


@kernel
def quat_unit(w: float, x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """se3's ``quat_normalize`` of one quaternion (wxyz) inside a kernel: q / ‖q‖, negated when w < 0."""
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    if w < 0.0:
        return -w, -x, -y, -z
    return w, x, y, z


@kernel
def _matrix_quaternion(M: Array) -> Array:
    """Shepperd's method (se3.matrix_to_quat): the branch of the largest of tr, m00, m11, m22 (the first on
    ties), then normalised with w ≥ 0."""
    m00, m11, m22 = M[0, 0], M[1, 1], M[2, 2]
    tr = m00 + m11 + m22
    best, top = 0, tr
    if m00 > top:
        best, top = 1, m00
    if m11 > top:
        best, top = 2, m11
    if m22 > top:
        best = 3
    if best == 0:
        s = math.sqrt(max(1.0 + tr, _EPS)) * 2.0
        w, x, y, z = 0.25 * s, (M[2, 1] - M[1, 2]) / s, (M[0, 2] - M[2, 0]) / s, (M[1, 0] - M[0, 1]) / s
    elif best == 1:
        s = math.sqrt(max(1.0 + m00 - m11 - m22, _EPS)) * 2.0
        w, x, y, z = (M[2, 1] - M[1, 2]) / s, 0.25 * s, (M[0, 1] + M[1, 0]) / s, (M[0, 2] + M[2, 0]) / s
    elif best == 2:
        s = math.sqrt(max(1.0 + m11 - m00 - m22, _EPS)) * 2.0
        w, x, y, z = (M[0, 2] - M[2, 0]) / s, (M[0, 1] + M[1, 0]) / s, 0.25 * s, (M[1, 2] + M[2, 1]) / s
    else:
        s = math.sqrt(max(1.0 + m22 - m00 - m11, _EPS)) * 2.0
        w, x, y, z = (M[1, 0] - M[0, 1]) / s, (M[0, 2] + M[2, 0]) / s, (M[1, 2] + M[2, 1]) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    out = np.empty(4)
    sign = -1.0 if w / n < 0.0 else 1.0
    out[0], out[1], out[2], out[3] = sign * (w / n), sign * (x / n), sign * (y / n), sign * (z / n)
    return out


@kernel
def _pose_matrices(p: Array, q: Array) -> Array:
    """se3.pose_matrix: R of q / ‖q‖ (se3.quat_to_matrix), translation p, last row (0, 0, 0, 1)."""
    n_poses = p.shape[0]
    T = np.zeros((n_poses, 4, 4))
    for i in range(n_poses):
        n = math.sqrt(q[i, 0] * q[i, 0] + q[i, 1] * q[i, 1] + q[i, 2] * q[i, 2] + q[i, 3] * q[i, 3])
        w, x, y, z = q[i, 0] / n, q[i, 1] / n, q[i, 2] / n, q[i, 3] / n
        T[i, 0, 0] = 1 - 2 * (y * y + z * z)
        T[i, 0, 1] = 2 * (x * y - w * z)
        T[i, 0, 2] = 2 * (x * z + w * y)
        T[i, 1, 0] = 2 * (x * y + w * z)
        T[i, 1, 1] = 1 - 2 * (x * x + z * z)
        T[i, 1, 2] = 2 * (y * z - w * x)
        T[i, 2, 0] = 2 * (x * z - w * y)
        T[i, 2, 1] = 2 * (y * z + w * x)
        T[i, 2, 2] = 1 - 2 * (x * x + y * y)
        T[i, 0, 3], T[i, 1, 3], T[i, 2, 3] = p[i, 0], p[i, 1], p[i, 2]
        T[i, 3, 3] = 1.0
    return T


def _warm_up() -> None:
    matrix_quaternion(np.eye(4))
    pose_matrices(np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0, 0.0]]))


register_warm_up(_warm_up)
