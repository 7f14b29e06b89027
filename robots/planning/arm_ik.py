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
    arm: ArmModel,
    T_world_object: npt.ArrayLike,
    T_tool_object: npt.ArrayLike,
    q_ref: npt.ArrayLike,
    *,
    validate: bool = True,
) -> IkSolution:
    """IkSolution(q (n, 6) [rad], reachable (n,)) for object poses (n, 4, 4), nearest ``q_ref`` (6,).

    ``validate=False``: the poses are rigid by construction (built by the caller: an interpolated pose, a
    grasp backed off along its normal), so ``ArmModel.ik`` skips its rigid-pose checks (same numbers)."""
    ik = getattr(arm, "ik", None)
    if ik is not None:
        result: IkSolution = (
            ik(T_world_object, T_tool_object, q_ref)
            if validate
            else ik(T_world_object, T_tool_object, q_ref, validate=False)
        )
        return result
    T = np.asarray(T_world_object, dtype=np.float64)
    T = T[None] if T.ndim == 2 else T
    T_base_flange = arm.flange_targets(T, T_tool_object)
    sol = solutions_within_limits(opw_inverse_kinematics(T_base_flange), arm.q_lower, arm.q_upper)
    return nearest_solution(sol, q_ref)


def approach_branch(
    arm: ArmModel,
    T_world_object: npt.ArrayLike,
    T_tool_objects: npt.ArrayLike,
    q_ref: npt.ArrayLike,
    *,
    max_jump_rad: float = 0.5,
) -> npt.NDArray[np.float64] | None:
    """IK of a straight approach that stays on one IK branch, nearest ``q_ref``.

    Args:
        T_world_object: (4, 4) the object.
        T_tool_objects: (m, 4, 4) the object in the tool frame along the approach, first = pre-grasp, last =
            grasp.
        q_ref: (6,) where the arm is [rad].
        max_jump_rad: consecutive samples of a usable branch differ by at most this per joint [rad].

    Returns:
        (m, 6) the joints along the approach on the usable branch whose first sample is nearest ``q_ref``, or
        None when no branch covers the whole approach within limits.
    """
    T_o = np.asarray(T_world_object, dtype=np.float64)
    T_to = np.asarray(T_tool_objects, dtype=np.float64)
    m = T_to.shape[0]
    T_base_flange = arm.flange_targets(np.broadcast_to(T_o, (m, 4, 4)), T_to)
    sol = solutions_within_limits(opw_inverse_kinematics(T_base_flange), arm.q_lower, arm.q_upper)
    q = sol.q  # (m, 8, 6)
    ok = sol.valid.all(axis=0)
    with np.errstate(invalid="ignore"):
        jumps = np.abs(np.diff(q, axis=0)).max(axis=(0, 2)) if m > 1 else np.zeros(8)
    ok &= np.nan_to_num(jumps, nan=np.inf) <= max_jump_rad
    if not ok.any():
        return None
    ref = np.asarray(q_ref, dtype=np.float64)
    cost = np.where(ok, np.nansum((q[0] - ref) ** 2, axis=-1), np.inf)
    return np.asarray(q[:, int(np.argmin(cost))], dtype=np.float64)
