"""Arms coupled to the object: one object step per tick that every coupled arm can follow exactly (§G).

While two grippers are on the cube (or one is closing in on it along its face normal), the arms must put the
object at the SAME pose every tick, or they squeeze it. So the object, not each arm, takes the step: from its
pose now toward the operator's target by the largest fraction ``s`` in (1, 1/2, 1/4, 1/8, 1/16) for which
every coupled arm has an IK solution nearest its last command, the step is within ``v_max·T_c`` and the guard
accepts it. The pose path is the SE(3) geodesic (position linear, rotation SLERP)::

    p(s) = p_now + s·(p_target − p_now),   q(s) = q_now ⊗ exp(s·log(q_now⁻¹ ⊗ q_target))

With no feasible fraction the object stays where it is and the reason is returned; then every coupled arm
keeps its last command only if it cannot make its own relative move (approach/retreat) either.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence, Set
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from robots.geometry.se3 import (
    matrix_to_quat,
    quat_conjugate,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_to_matrix,
)
from robots.kinematics.arm_model import ArmModel, ik_arms
from robots.planning.arm_ik import arm_ik
from robots.planning.joint_motion import within_speed_limits

if TYPE_CHECKING:
    from robots.safety.command_guard import CommandGuard

Array = npt.NDArray[np.float64]

_SAME_POSE_TOL = 1e-6
"""A member whose object pose differs from the target by less than this keeps its joints (matrix entries)."""

STEP_FRACTIONS = (1.0, 0.5, 0.25, 0.125, 0.0625)
"""Fractions of the way to the target tried, largest first."""


def interpolate_pose(T_a: npt.ArrayLike, T_b: npt.ArrayLike, s: float) -> Array:
    """(4, 4) the pose a fraction ``s`` ∈ [0, 1] along the SE(3) geodesic from ``T_a`` to ``T_b``."""
    A = np.asarray(T_a, dtype=np.float64)
    B = np.asarray(T_b, dtype=np.float64)
    qa = matrix_to_quat(A[:3, :3])
    qb = matrix_to_quat(B[:3, :3])
    rel = quat_multiply(quat_conjugate(qa), qb)
    if rel[0] < 0.0:  # short arc
        rel = -rel
    q = quat_multiply(qa, quat_exp(s * quat_log(rel)))
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(q)
    T[:3, 3] = A[:3, 3] + s * (B[:3, 3] - A[:3, 3])
    return T


@dataclass(frozen=True)
class CoupledArm:
    """One arm coupled to the object this tick."""

    robot_id: str
    T_tool_object: Array
    """(4, 4) the object in this arm's tool frame for this tick (a grasp, or a grasp backed off along the face
    normal during an approach or retreat)."""
    q_last: Array
    """(6,) the arm's last accepted command [rad]."""
    T_world_object_now: Array | None = None
    """(4, 4) the object's pose at ``q_last`` with ``T_tool_object`` (its FK), when the caller has it already;
    None: computed here."""
    q_target: Array | None = None
    """(6,) the IK of the whole step (the target itself) nearest ``q_last``, when the caller solved it already
    (reachable); None: solved here."""


@dataclass(frozen=True)
class CoupledStep:
    """The outcome of one coupled tick."""

    T_world_object: Array
    """(4, 4) where the object is put this tick (unchanged when ``reason`` is set)."""
    commands: dict[str, Array]
    """(6,) command per coupled arm [rad] (the last one when ``reason`` is set)."""
    fraction: float
    """The fraction of the way to the target taken (0 when held)."""
    reason: str | None
    """Why no fraction was feasible (None on success)."""
    limited_by: str | None = None
    """Why the larger fractions were not feasible (None when the whole step was)."""


def _already_there(m: CoupledArm, T: Array, arms: Mapping[str, ArmModel]) -> bool:
    """The member's object frame at its last command is ``T`` (4, 4) to within ``_SAME_POSE_TOL``."""
    T_here = (
        np.asarray(arms[m.robot_id].object_pose(m.q_last, m.T_tool_object), dtype=np.float64)
        if m.T_world_object_now is None
        else m.T_world_object_now
    )
    return float(np.max(np.abs(T_here - T))) <= _SAME_POSE_TOL


def _solve(
    members: Sequence[CoupledArm], T: Array, arms: Mapping[str, ArmModel], *, validate_target: bool
) -> dict[str, Array | None]:
    """(6,) IK of the object at ``T`` (4, 4) nearest each member's last command [rad], None if unreachable.

    ``validate_target``: ``T`` is the caller's (the target): checked as ``ArmModel.ik`` checks it; the other
    poses are built in this module (rigid). The members' ``T_tool_object`` are built by the callers from the
    grasps (rigid). A member's ``q_target`` (the caller's own IK of the target) is used as it is."""
    out: dict[str, Array | None] = {}
    todo: list[CoupledArm] = []
    for m in members:
        if validate_target and m.q_target is not None:
            out[m.robot_id] = m.q_target
        else:
            todo.append(m)
    if not todo:
        return out
    models = [arms[m.robot_id] for m in todo]
    if len(todo) == 1 or not all(isinstance(a, ArmModel) for a in models):
        for m, arm in zip(todo, models, strict=True):
            sol = arm_ik(arm, T[None], m.T_tool_object, m.q_last, validate=validate_target)
            out[m.robot_id] = (
                np.asarray(sol.q, dtype=np.float64)[0] if bool(np.asarray(sol.reachable)[0]) else None
            )
        return out
    if validate_target:  # the checks ArmModel.ik makes of the target (raises as it does)
        models[0].flange_targets(T, todo[0].T_tool_object)
    sols = ik_arms(models, [T[None]] * len(todo), [m.T_tool_object[None] for m in todo], [m.q_last for m in todo])
    for m, sol in zip(todo, sols, strict=True):
        out[m.robot_id] = np.asarray(sol.q, dtype=np.float64)[0] if bool(np.asarray(sol.reachable)[0]) else None
    return out


def coupled_step(
    members: Sequence[CoupledArm],
    T_world_object: npt.ArrayLike,
    T_world_target: npt.ArrayLike,
    *,
    arms: Mapping[str, ArmModel],
    guard: CommandGuard,
    comm_period_s: float,
    q_others: Mapping[str, Array],
    holder_ids: Set[str],
    transfer_ids: Set[str],
    fractions: Sequence[float] = STEP_FRACTIONS,
) -> CoupledStep:
    """Move the object toward the target as far as every coupled arm can follow (see module).

    Args:
        members: the coupled arms with their tool→object transforms for this tick.
        T_world_object: (4, 4) the object's pose now.
        T_world_target: (4, 4) where the operator wants it.
        arms: arm models by id.
        guard: every member's command is checked (against obstacles, the line of sight, every other arm).
        comm_period_s: T_c [s].
        q_others: commands of the arms that are not members (this tick) [rad].
        holder_ids, transfer_ids: passed to the guard.
        fractions: fractions tried, largest first; include 0.0 to allow a pure relative move of a member.
    """
    T_now = np.asarray(T_world_object, dtype=np.float64)
    T_goal = np.asarray(T_world_target, dtype=np.float64)
    reason = "no coupled arm"
    first_failure: str | None = None
    for s in fractions:
        T = T_goal if s == 1.0 else (T_now if s == 0.0 else interpolate_pose(T_now, T_goal, s))
        commands: dict[str, Array] = {}
        failed: str | None = None
        # the IK of every member that must move, in one closed-form call (the poses of one step are solved
        # together; each member's result is the same as its own call)
        moving = [m for m in members if not _already_there(m, T, arms)]
        solved = _solve(moving, T, arms, validate_target=s == 1.0)
        for m in members:
            arm = arms[m.robot_id]
            if m.robot_id not in solved:
                # the arm already holds the object there: stay put (at a wrist singularity the IK may return
                # another J4/J6 split of the same pose, which would look like a jump)
                commands[m.robot_id] = m.q_last.copy()
                continue
            q_sol = solved[m.robot_id]
            if q_sol is None:
                failed = f"{m.robot_id} cannot reach the object pose (no IK solution)"
                break
            q = q_sol
            if not within_speed_limits(m.q_last, q, arm.v_max, comm_period_s):
                failed = f"{m.robot_id} cannot follow within its joint speed limits"
                break
            commands[m.robot_id] = q
        if failed is None:
            for m in members:
                others = {**q_others, **{k: v for k, v in commands.items() if k != m.robot_id}}
                verdict = guard.check(
                    m.robot_id,
                    m.q_last,
                    commands[m.robot_id],
                    q_others=others,
                    T_world_object=T,
                    holder_ids=holder_ids,
                    transfer_ids=transfer_ids,
                    log=False,
                    report_distance=False,
                )
                if not verdict.accepted:
                    failed = verdict.reason or f"{m.robot_id}: refused by the guard"
                    break
        if failed is None and s > 0.0:
            # the camera's line of sight moves with the object: the arms standing still must stay out of it too
            failed = guard.line_of_sight_clear_of_others(
                q_others, T_world_object_from=T_now, T_world_object_to=T, holder_ids=holder_ids
            )
        if failed is None:
            return CoupledStep(T, commands, float(s), None, first_failure)
        reason = failed
        first_failure = first_failure or failed
    held = {m.robot_id: m.q_last.copy() for m in members}
    return CoupledStep(T_now.copy(), held, 0.0, reason, first_failure)
