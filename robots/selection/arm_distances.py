"""Per link: the nearest other arm and the clearance left after the margins, in one compiled pass (§III-D).

The selection cycle measures each candidate configuration's link capsules against every arm where it is now:
their bodies with the safety margin, their grippers with the (smaller) handover margin (two grippers on the
shared cube), each robot's own capsules left out. Per link the nearest thing is the scene's (static
obstacles, line of sight) unless an arm's body is strictly closer, and another arm's gripper if it is closer
still. :func:`arm_clearances` returns what :meth:`robots.selection.evaluator.Evaluator._distances_of` used to
assemble from an (n, c, b + g) matrix of :func:`robots.collision.segment_distance.capsule_surface_distances`
with numpy (mask, argmin, take_along_axis, where, minimum: one call per step), the same numbers, from the same
segment–segment kernel (:func:`robots.collision.segment_distance.capsule_pair_distance`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.collision.segment_distance import capsule_pair_distance
from robots.compiled import kernel, register_warm_up
from robots.kernel_arrays import as_kernel_array, as_kernel_indices

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class ArmClearances:
    """Per configuration (n) and link (c) of :func:`arm_clearances`."""

    clearance: Array
    """(n, c) [m]: min(distance to the scene or the nearest other arm's body − safety distance, distance to the
    nearest other arm's gripper − handover safety distance)."""
    distance: Array
    """(n, c) [m]: the smallest raw surface distance to the scene or any other arm's capsule."""
    nearest_robot: IntArray
    """(n, c) index of the robot that distance is to, −1 where it is the scene's."""
    min_distance: Array
    """(n,) [m]: the smallest :attr:`distance` over the links."""
    nearest_link: IntArray
    """(n,) the link of :attr:`min_distance` (the first of equals)."""


@kernel
def _arm_clearances_kernel(
    S: Array,
    radii: Array,
    O: Array,  # noqa: E741
    o_radii: Array,
    col_robot: IntArray,
    n_body: int,
    row_robot: IntArray,
    scene_d: Array,
    safety_distance: float,
    handover_safety_distance: float,
    clearance: Array,
    distance: Array,
    nearest_robot: IntArray,
    min_distance: Array,
    nearest_link: IntArray,
) -> None:
    n, c = scene_d.shape
    m = O.shape[0]
    inf = np.inf
    for k in range(n):
        own = row_robot[k]
        for l in range(c):  # noqa: E741
            row = k * c + l
            body_d, k_body = inf, 0  # the first of equal minima, as numpy's argmin
            for j in range(n_body):
                if col_robot[j] != own:
                    x = capsule_pair_distance(S, row, radii[l], O, j, o_radii[j])
                    if x < body_d:
                        body_d, k_body = x, j
            grip_d, k_grip = inf, n_body
            for j in range(n_body, m):
                if col_robot[j] != own:
                    x = capsule_pair_distance(S, row, radii[l], O, j, o_radii[j])
                    if x < grip_d:
                        grip_d, k_grip = x, j
            sd = scene_d[k, l]
            if body_d < sd:  # an arm's body strictly closer than the scene's nearest
                ld, who = body_d, col_robot[k_body]
            else:
                ld, who = sd, -1
            clear = ld - safety_distance
            g = grip_d - handover_safety_distance
            if g < clear:
                clear = g
            if grip_d < ld:  # a link whose nearest thing is another arm's gripper names that arm
                ld, who = grip_d, col_robot[k_grip]
            clearance[k, l] = clear
            distance[k, l] = ld
            nearest_robot[k, l] = who
        best, j_best = distance[k, 0], 0
        for l in range(1, c):  # noqa: E741
            if distance[k, l] < best:
                best, j_best = distance[k, l], l
        min_distance[k] = best
        nearest_link[k] = j_best


def arm_clearances(
    segments: Array,
    radii: Array,
    arm_segments: Array,
    arm_radii: Array,
    arm_robot: IntArray,
    n_body: int,
    row_robot: IntArray,
    scene_distance: Array,
    *,
    safety_distance: float,
    handover_safety_distance: float,
) -> ArmClearances:
    """Clearances of n configurations' c link capsules to the scene and the other arms.

    segments: (n, c, 2, 3) link capsule axes [m], radii (c,) [m]; arm_segments (m, 2, 3), arm_radii (m,): every
    arm's body capsules (the first ``n_body``), then every arm's gripper capsules; arm_robot (m,): the robot
    index of each; row_robot (n,): the robot index of each configuration (its own capsules are left out);
    scene_distance (n, c) [m]: each link's distance to the scene (``CollisionScene.link_distances``);
    safety_distance, handover_safety_distance [m]: the margins of bodies and of grippers.
    """
    S = as_kernel_array(segments)
    n, c = S.shape[:2]
    O = as_kernel_array(arm_segments)  # noqa: E741
    m = O.shape[0]
    if S.shape[2:] != (2, 3) or O.shape[1:] != (2, 3) or not 0 <= n_body <= m:
        raise ValueError(f"segments (n, c, 2, 3) and arm_segments (m, 2, 3) expected, got {S.shape}, {O.shape}")
    if c == 0 or np.shape(radii) != (c,) or np.shape(arm_radii) != (m,) or np.shape(arm_robot) != (m,):
        raise ValueError(f"radii ({c},) > 0 links, arm_radii and arm_robot ({m},) expected")
    if np.shape(row_robot) != (n,) or np.shape(scene_distance) != (n, c):
        raise ValueError(f"row_robot ({n},) and scene_distance ({n}, {c}) expected")
    out = ArmClearances(
        clearance=np.empty((n, c)),
        distance=np.empty((n, c)),
        nearest_robot=np.empty((n, c), dtype=np.int64),
        min_distance=np.empty(n),
        nearest_link=np.empty(n, dtype=np.int64),
    )
    _arm_clearances_kernel(
        S.reshape(n * c, 2, 3),
        as_kernel_array(radii),
        O,
        as_kernel_array(arm_radii),
        as_kernel_indices(arm_robot),
        int(n_body),
        as_kernel_indices(row_robot),
        as_kernel_array(scene_distance),
        float(safety_distance),
        float(handover_safety_distance),
        out.clearance,
        out.distance,
        out.nearest_robot,
        out.min_distance,
        out.nearest_link,
    )
    return out


def _warm_up() -> None:
    seg = np.array([[[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])
    arm_clearances(
        seg[None],
        np.array([0.05]),
        np.concatenate([seg + 1.0, seg + 2.0]),
        np.array([0.05, 0.05]),
        np.array([1, 1]),
        1,
        np.array([0]),
        np.array([[0.5]]),
        safety_distance=0.05,
        handover_safety_distance=0.01,
    )


register_warm_up(_warm_up)
