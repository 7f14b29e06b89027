"""IK of the object frame, nearest a reference, within limits: ``ArmModel.ik`` when the model has it, else the
same composition from its parts (flange target → OPW branches → within limits → nearest), so the planning code
runs on either version of the kinematics contract."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from robots.kinematics.ik_solution import IkSolution
from robots.kinematics.opw_inverse_kinematics import (
    nearest_solution,
    opw_inverse_kinematics,
    solutions_within_limits,
)

if TYPE_CHECKING:
    from robots.kinematics.arm_model import ArmModel


def arm_ik(
    arm: ArmModel, T_world_object: npt.ArrayLike, T_tool_object: npt.ArrayLike, q_ref: npt.ArrayLike
) -> IkSolution:
    """IkSolution(q (n, 6) [rad], reachable (n,)) for object poses (n, 4, 4), nearest ``q_ref`` (6,)."""
    ik = getattr(arm, "ik", None)
    if ik is not None:
        result: IkSolution = ik(T_world_object, T_tool_object, q_ref)
        return result
    T = np.asarray(T_world_object, dtype=np.float64)
    T = T[None] if T.ndim == 2 else T
    T_base_flange = arm.flange_targets(T, T_tool_object)
    sol = solutions_within_limits(opw_inverse_kinematics(T_base_flange), arm.q_lower, arm.q_upper)
    return nearest_solution(sol, q_ref)
