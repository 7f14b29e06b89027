"""Where an idle arm waits (§G, beyond the paper): near the pre-grasp of its best grasp, out of the way.

The paper leaves the idle arms' posture as future work. Here an idle arm aims at its best grasp (from the
last :class:`~robots.selection.selection_result.SelectionResult`) backed off along the face normal by a few
multiples of the pre-grasp standoff, ``T_world_tool = T_world_object · T_object_tool(g) · Trans(0, 0, −f·d)``
for f in ``backoff_factors`` (default 2×, then 1.5×, 2.5×, 3×, and the pre-grasp itself as a last resort in a
cramped cell); among the reachable candidates it takes the one with the most clearance (capped at
``wanted_clearance_m``, so that among clear candidates the earliest factor wins) from the active
arm's capsules, the static obstacles and the camera's line of sight. With no reachable candidate it falls
back to ``home_q``. Every move toward the target is still stepped and guard-checked like the active arm's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from robots.collision.segment_distance import capsule_pair_distances
from robots.geometry.se3 import pose_inverse, translation
from robots.planning.arm_ik import arm_ik

if TYPE_CHECKING:
    from robots.collision.collision_scene import CollisionScene
    from robots.kinematics.arm_model import ArmModel

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class IdlePosture:
    """An idle arm's target."""

    q: Array
    """(6,) target configuration [rad]."""
    grasp: int | None
    """The grasp it waits near (None: home)."""
    backoff_m: float
    """Distance of the tool from the grasp along the face normal [m] (0 for home)."""
    clearance_m: float
    """Smallest distance of its capsules to the active arm, obstacles and the line of sight [m]."""
    source: str
    """"pregrasp" or "home"."""


def idle_posture(
    arm: ArmModel,
    *,
    T_world_object: npt.ArrayLike,
    grasp: int | None,
    T_object_tool: npt.ArrayLike | None,
    standoff_m: float,
    q_ref: npt.ArrayLike,
    home_q: npt.ArrayLike,
    active: tuple[Array, Array] | None,
    scene: CollisionScene | None,
    backoff_factors: Sequence[float] = (2.0, 1.5, 2.5, 3.0, 1.0),
    wanted_clearance_m: float = 0.10,
) -> IdlePosture:
    """The idle target of ``arm`` (see module).

    Args:
        arm: the idle arm.
        T_world_object: (4, 4) the object now.
        grasp, T_object_tool: its best grasp and that grasp's (4, 4) tool pose in the object frame
            (None: home).
        standoff_m: the pre-grasp standoff [m].
        q_ref: (6,) its last command [rad]; the IK nearest to it is used.
        home_q: (6,) fallback [rad].
        active: the active arm's (segments (c, 2, 3), radii (c,)) [m], or None.
        scene: obstacles and line of sight, or None.
    """
    T_obj = np.asarray(T_world_object, dtype=np.float64)
    q_home = np.asarray(home_q, dtype=np.float64)
    candidates: list[tuple[float, float, Array]] = []  # (back-off [m], clearance [m], q), in preference order
    if grasp is not None and T_object_tool is not None:
        T_ot = np.asarray(T_object_tool, dtype=np.float64)
        for f in backoff_factors:
            d = f * standoff_m
            T_tool_object = pose_inverse(T_ot @ translation(0.0, 0.0, -d))
            sol = arm_ik(arm, T_obj[None], T_tool_object, q_ref)
            if bool(np.asarray(sol.reachable)[0]):
                q = np.asarray(sol.q, dtype=np.float64)[0]
                candidates.append((d, _clearance(arm, q, T_obj, active, scene), q))
    if not candidates:
        return IdlePosture(q_home.copy(), None, 0.0, _clearance(arm, q_home, T_obj, active, scene), "home")
    # most clearance up to the wanted one; among equals, the first in ``backoff_factors`` order
    best = max(range(len(candidates)), key=lambda i: (min(candidates[i][1], wanted_clearance_m), -i))
    d, clearance, q = candidates[best]
    return IdlePosture(q, grasp, d, clearance, "pregrasp")


def _clearance(
    arm: ArmModel,
    q: Array,
    T_world_object: Array,
    active: tuple[Array, Array] | None,
    scene: CollisionScene | None,
) -> float:
    segments = np.asarray(arm.capsule_segments(q[None]))[0]
    best = float("inf")
    if active is not None:
        best = float(np.min(capsule_pair_distances(segments, arm.capsule_radii, active[0], active[1])))
    if scene is not None:
        d = scene.link_distances(segments[None], arm.capsule_radii, T_world_object=T_world_object, others=[])
        best = min(best, float(np.min(d.distance)))
    return best
