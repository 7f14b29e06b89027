"""World points fixed to the joints of a serial chain, many configurations in one compiled pass.

The kernel of :meth:`robots.kinematics.serial_chain.SerialChain.points_on_joints` (every link capsule's axis
end points of every configuration a selection cycle or a guard check measures). For a point ``x`` fixed in
joint ``j``'s frame, with the chain's axis frames ``G_j = R_world_j · P_j`` (see ``serial_chain``)::

    p_world = p_j + R_j · x = p_j + G_j · (P_jᵀ · x)

so ``v = P_jᵀ · x`` is constant and each point costs a 3×3 mix of ``G_j``'s columns per configuration.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@kernel
def points_on_joints_kernel(G: Array, p: Array, P: Array, joints: IntArray, local: Array, out: Array) -> None:
    """out (n, k, e, 3) [m]: world points of ``local`` (k, e, 3), row ``r`` fixed to chain joint ``joints[r]``
    (−1: fixed in the world, copied), for the axis frames ``G`` (n_joints, 3 columns, 3, n) and origins ``p``
    (n_joints, 3, n) [m] of n configurations; ``P`` (n_joints, 3, 3) the chain's constant axis rotations."""
    n = p.shape[2]
    k, e = local.shape[0], local.shape[1]
    v = np.empty((k, e, 3))
    for r in range(k):
        j = joints[r]
        for q in range(e):
            x0, x1, x2 = local[r, q, 0], local[r, q, 1], local[r, q, 2]
            for c in range(3):  # v = P_jᵀ · x: component c is column c of P_j dotted with x
                v[r, q, c] = local[r, q, c] if j < 0 else (x0 * P[j, 0, c] + x1 * P[j, 1, c]) + x2 * P[j, 2, c]
    for s in range(n):
        for r in range(k):
            j = joints[r]
            for q in range(e):
                if j < 0:
                    out[s, r, q, 0], out[s, r, q, 1], out[s, r, q, 2] = v[r, q, 0], v[r, q, 1], v[r, q, 2]
                    continue
                v0, v1, v2 = v[r, q, 0], v[r, q, 1], v[r, q, 2]
                for i in range(3):  # p_world = p_j + G_j · v
                    out[s, r, q, i] = p[j, i, s] + ((v0 * G[j, 0, i, s] + v1 * G[j, 1, i, s]) + v2 * G[j, 2, i, s])


def _warm_up() -> None:
    G = np.broadcast_to(np.eye(3)[None, :, :, None], (1, 3, 3, 2)).copy()
    out = np.empty((2, 2, 2, 3))
    local = np.ones((2, 2, 3))
    points_on_joints_kernel(G, np.zeros((1, 3, 2)), np.eye(3)[None].copy(), np.array([0, -1]), local, out)


register_warm_up(_warm_up)
