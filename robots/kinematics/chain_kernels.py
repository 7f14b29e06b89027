"""Compiled loops of :class:`robots.kinematics.serial_chain.SerialChain`: the forward pass and the point Jacobians.

The same recursion as the numpy code they replaced (see serial_chain's module docstring), one loop over the
samples instead of a handful of numpy calls per joint (each ~3 µs of overhead on arrays of a few hundred
samples). Layouts are serial_chain's "structure of arrays", sample axis last: ``G`` (m, 3 columns,
3 components, n), ``p`` (m, 3, n). Inputs are validated by the Python callers (finite, shapes).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@kernel
def chain_forward_kernel(C: Array, u: Array, p0: Array, Q: Array, G: Array, p: Array) -> None:
    """Joint axis frames ``G`` (m, 3, 3, n) and origins ``p`` (m, 3, n) [m] of ``Q`` (n, m) [rad], in place.

    ``G_i = G_{i−1} · C_i · Rz(q_i)`` (``G_{−1} = I``), ``p_i = p_{i−1} + G_{i−1} · u_i`` (``p_0`` the first
    joint's placement); ``C`` (m, 3, 3), ``u`` (m, 3), ``p0`` (3,).
    """
    n, m = Q.shape
    H = np.empty((3, 3))
    for s in range(n):
        for i in range(m):
            if i == 0:
                for j in range(3):  # G_{−1} = I: H = C_0
                    for r in range(3):
                        H[j, r] = C[0, r, j]
                for r in range(3):
                    p[0, r, s] = p0[r]
            else:
                # H = G_{i−1} · C_i by column: H[:, j] = Σ_k G_{i−1}[:, k] · C_i[k, j]
                for j in range(3):
                    for r in range(3):
                        H[j, r] = G[i - 1, 0, r, s] * C[i, 0, j] + G[i - 1, 1, r, s] * C[i, 1, j]
                        H[j, r] += G[i - 1, 2, r, s] * C[i, 2, j]
                for r in range(3):
                    acc = u[i, 0] * G[i - 1, 0, r, s] + u[i, 1] * G[i - 1, 1, r, s]
                    acc += u[i, 2] * G[i - 1, 2, r, s]
                    p[i, r, s] = p[i - 1, r, s] + acc
            c = np.cos(Q[s, i])
            sn = np.sin(Q[s, i])
            for r in range(3):  # · Rz(q): col0 = c·h0 + s·h1, col1 = c·h1 − s·h0, col2 = h2
                G[i, 0, r, s] = H[0, r] * c + H[1, r] * sn
                G[i, 1, r, s] = H[1, r] * c - H[0, r] * sn
                G[i, 2, r, s] = H[2, r]


@kernel
def point_on_last_kernel(G: Array, p: Array, v: Array, index: IntArray, out: Array) -> None:
    """World points ``out`` (3, n) [m] fixed to the last joint: ``p_last + G_last · v[index[s]]``.

    ``G`` (3, 3, n), ``p`` (3, n) the last joint's axis frame and origin; ``v`` (g, 3) the points in that axis
    frame (``P_lastᵀ · t``); ``index`` (n,) which point each sample carries.
    """
    n = p.shape[1]
    for s in range(n):
        w = v[index[s]]
        for r in range(3):
            out[r, s] = p[r, s] + (G[0, r, s] * w[0] + G[1, r, s] * w[1] + G[2, r, s] * w[2])


@kernel
def point_jacobians_kernel(G: Array, p: Array, point: Array, J: Array) -> None:
    """Jacobians ``J`` (n, 6, m) of a point (3, n) on the last joint, in place; ``G``, ``p`` all joints'.

    Column i: ``(z_i × (p_point − p_i), z_i)``, ``z_i = G[i, 2]`` the world axis of joint i.
    """
    m = G.shape[0]
    n = point.shape[1]
    for s in range(n):
        for i in range(m):
            zx, zy, zz = G[i, 2, 0, s], G[i, 2, 1, s], G[i, 2, 2, s]
            rx = point[0, s] - p[i, 0, s]
            ry = point[1, s] - p[i, 1, s]
            rz = point[2, s] - p[i, 2, s]
            J[s, 0, i] = zy * rz - zz * ry
            J[s, 1, i] = zz * rx - zx * rz
            J[s, 2, i] = zx * ry - zy * rx
            J[s, 3, i] = zx
            J[s, 4, i] = zy
            J[s, 5, i] = zz


def _warm_up() -> None:
    m, n = 2, 2
    C = np.broadcast_to(np.eye(3), (m, 3, 3)).copy()
    u = np.zeros((m, 3))
    p0 = np.zeros(3)
    for a in (C, u, p0):  # SerialChain's constants are read-only: numba compiles that signature
        a.flags.writeable = False
    G = np.empty((m, 3, 3, n))
    p = np.empty((m, 3, n))
    chain_forward_kernel(C, u, p0, np.zeros((n, m)), G, p)
    pt = np.empty((3, n))
    point_on_last_kernel(G[-1], p[-1], np.zeros((1, 3)), np.zeros(n, dtype=np.int64), pt)
    point_jacobians_kernel(G, p, pt, np.empty((n, 6, m)))


register_warm_up(_warm_up)
