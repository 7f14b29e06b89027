"""The IK targets of a batch of object poses held on a few grasps, composed in one compiled pass.

``T_base_flange = T_base_world · T_world_object · T_object_flange`` with ``T_object_flange =
(T_flange_tool · T_tool_object)⁻¹`` (the grasp's flange pose in the object frame, a handful per cycle). The
per-cycle evaluator solves a few hundred such poses per cycle, made of a few distinct object poses (the
predicted means, the samples of Ω) and a few grasps: the kernel picks both by index instead of the (n, 4, 4)
broadcasts and the two batched numpy products they cost. The reference it is tested against is that numpy
product (``tests/robots/kinematics/test_flange_targets.py``); the products are summed in numpy's order
(``(T_base_world · T_world_object) · T_object_flange``, each entry ``Σ_k`` from k = 0), so the poses agree to
rounding.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@kernel
def flange_targets_kernel(
    T_base_world: Array,
    base_index: IntArray,
    T_world_object: Array,
    object_index: IntArray,
    T_object_flange: Array,
    grasp_index: IntArray,
    out: Array,
) -> None:
    """``out[s] = (T_base_world[base_index[s]] · T_world_object[object_index[s]]) · T_object_flange[
    grasp_index[s]]``: (a, 4, 4), (n,), (m, 4, 4), (n,), (g, 4, 4), (n,) → out (n, 4, 4) [m].

    Inputs checked by the caller: indices in range, poses rigid (the product is computed in full anyway)."""
    A = np.empty((4, 4))
    for s in range(out.shape[0]):
        B = T_base_world[base_index[s]]
        W = T_world_object[object_index[s]]
        F = T_object_flange[grasp_index[s]]
        for r in range(4):
            for c in range(4):
                acc = B[r, 0] * W[0, c]
                for k in range(1, 4):
                    acc += B[r, k] * W[k, c]
                A[r, c] = acc
        for r in range(4):
            for c in range(4):
                acc = A[r, 0] * F[0, c]
                for k in range(1, 4):
                    acc += A[r, k] * F[k, c]
                out[s, r, c] = acc


def _warm_up() -> None:
    eye = np.eye(4)[None]
    zero = np.zeros(1, dtype=np.int64)
    flange_targets_kernel(eye.copy(), zero, eye.copy(), zero.copy(), eye.copy(), zero.copy(), np.empty((1, 4, 4)))


register_warm_up(_warm_up)
