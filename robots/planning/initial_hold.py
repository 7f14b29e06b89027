"""Where the object starts: its holder, grasp and joints at ``object.initial_pose`` (beyond the paper).

The cell names the holder (``object.initial_holder``, default the first robot) and may name the grasp
(``object.initial_grasp``). Without one, the holder takes, among the grasps whose closed-form IK within the joint
limits reaches the initial pose, the one whose joints (on the IK branch nearest ``home_q``) are nearest its home
posture: the smallest move from where a real arm waits. The feasibility oracle starts its chains from the same
hold when asked to compare with the service (:func:`robots.feasibility.feasibility_report.report_at`), since a
different first grasp can change how far a task goes (a cell designed for one task names its grasp).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from robots.geometry.se3 import pose_inverse, pose_matrix
from robots.kinematics.cube_grasps import object_grasps
from robots.planning.arm_ik import arm_ik

if TYPE_CHECKING:
    from config.schema import CellConfig
    from robots.kinematics.arm_model import ArmModel

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class InitialHold:
    """The object's first holder."""

    robot_id: str
    grasp: int
    q: Array
    """(6,) its joints at the initial pose [rad]."""


def initial_hold(cell: CellConfig, arms: dict[str, ArmModel]) -> InitialHold | None:
    """The initial holder, grasp and joints of ``cell`` (see the module); None when the holder cannot hold the
    object at its initial pose with any allowed grasp."""
    holder = cell.object.initial_holder or cell.robots[0].id
    home = np.asarray(next(r.home_q for r in cell.robots if r.id == holder), dtype=np.float64)
    T0 = pose_matrix(cell.object.initial_pose.position, cell.object.initial_pose.orientation)
    T_object_tool = object_grasps(cell.object)
    g0 = cell.object.initial_grasp
    grasps = [g0] if g0 is not None else list(range(T_object_tool.shape[0]))
    best: InitialHold | None = None
    best_d = np.inf
    for g in grasps:
        sol = arm_ik(arms[holder], T0[None], pose_inverse(T_object_tool[g]), home)
        if bool(sol.reachable[0]):
            d = float(np.linalg.norm(sol.q[0] - home))
            if d < best_d:
                best_d, best = d, InitialHold(holder, g, np.asarray(sol.q[0], dtype=np.float64))
    return best


__all__ = ["InitialHold", "initial_hold"]
