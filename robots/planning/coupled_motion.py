"""Arms coupled to the object: one object step per tick that every coupled arm can follow exactly (§G).

While two grippers are on the cube (or one is closing in on it along its face normal), the arms must put the
object at the SAME pose every tick, or they squeeze it. So the object, not each arm, takes the step: from its
pose now toward the operator's target by the largest fraction ``s`` in (1, 1/2, 1/4, 1/8, 1/16) for which
every coupled arm has an IK solution nearest its last command, the step is within ``v_max·T_c`` and the guard
accepts it. The pose path is the SE(3) geodesic (position linear, rotation SLERP)::

    p(s) = p_now + s·(p_target − p_now),   q(s) = q_now ⊗ exp(s·log(q_now⁻¹ ⊗ q_target))

With no feasible fraction the object stays where it is and the reason is returned; then every coupled arm
keeps its last command only if it cannot make its own relative move (approach/retreat) either.

**Acceleration limits** (arms with a finite ``a_max``, :mod:`robots.planning.joint_acceleration`): the object's
motion is limited once, for all coupled arms together. With the IK at the object's pose now (s = 0, the
members' own relative moves only) and at the largest reachable fraction s_a, each joint's step is modelled
as affine in s, ``Δq(s) ≈ Δq(0) + (s/s_a)·(Δq(s_a) − Δq(0))``; the speed and acceleration limits
(``|Δq − v_last·T_c| ≤ a_max·T_c²``) and, when s_a reaches the target, the stopping rule (from this step's
speed every joint can still stop at the target: the object arrives at rest instead of stopping dead) bound s
to an interval. Its largest value is tried first, then its middle and its smallest; each is solved by IK and
checked exactly (speed, acceleration, the guard with the arms' common braking path). When none passes, the
coupled arms brake together (:func:`~robots.planning.joint_acceleration.coupled_braking_paths`: one β per
period for all of them, the stop the guard checked when their last commands were accepted) and the reason
is returned; the object goes where the holder's braking command puts it.
"""

from __future__ import annotations

import dataclasses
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
from robots.planning.joint_acceleration import coupled_braking_paths, stopping_speed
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
    v_last: Array | None = None
    """(6,) the commanded joint velocity of ``q_last`` [rad/s]; None: at rest."""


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
    braking: bool = False
    """No step was feasible and the coupled arms brake (their commands are braking steps, see module)."""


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
    if any(np.isfinite(_a_max(arms[m.robot_id])).any() for m in members):
        return _accel_limited_step(
            members,
            T_now,
            T_goal,
            arms=arms,
            guard=guard,
            comm_period_s=comm_period_s,
            q_others=q_others,
            holder_ids=holder_ids,
            transfer_ids=transfer_ids,
            fractions=fractions,
        )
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
                    v_last=m.v_last,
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


# ----------------------------------------------------------------------------------------------------------
# acceleration limits (see module)

_FRACTION_EPS = 1e-12
"""Bounds of the fraction interval closer than this count as equal."""


def _a_max(arm: ArmModel) -> Array:
    a = getattr(arm, "a_max", None)
    return np.full(6, np.inf) if a is None else np.asarray(a, dtype=np.float64)


def _v_last(m: CoupledArm) -> Array:
    return np.zeros(6) if m.v_last is None else np.asarray(m.v_last, dtype=np.float64)


def _pose_at(T_now: Array, T_goal: Array, s: float) -> Array:
    return T_goal if s == 1.0 else (T_now if s == 0.0 else interpolate_pose(T_now, T_goal, s))


def _solve_all(
    members: Sequence[CoupledArm], T: Array, arms: Mapping[str, ArmModel], *, validate_target: bool
) -> dict[str, Array] | None:
    """(6,) every member's IK of the object at ``T`` [rad] (its last command where it already holds it
    there), None when one has none."""
    moving = [m for m in members if not _already_there(m, T, arms)]
    solved = _solve(moving, T, arms, validate_target=validate_target)
    out: dict[str, Array] = {}
    for m in members:
        if m.robot_id not in solved:
            out[m.robot_id] = m.q_last.copy()
            continue
        q = solved[m.robot_id]
        if q is None:
            return None
        out[m.robot_id] = q
    return out


def _fraction_interval(
    members: Sequence[CoupledArm],
    q_zero: Mapping[str, Array],
    q_anchor: Mapping[str, Array],
    arms: Mapping[str, ArmModel],
    dt_s: float,
    *,
    stop_at_anchor: bool,
) -> tuple[float, float]:
    """[σ_lo, σ_hi] ⊂ [0, 1]: the fractions of the anchor's step that keep every member's joints within the
    speed and acceleration limits under the affine model (see module); σ_lo > σ_hi when there is none.

    Per joint, with d0 = Δq(0), e = Δq(s_a) − Δq(0): ``lo ≤ d0 + σ·e ≤ hi``, ``lo/hi = v_last·dt ∓ a·dt²``
    (within ``∓ v_max·dt``); and, toward the target, ``σ·|e| ≤ v_stop(|e|)·dt`` (the stopping rule), which
    yields to the lower bound where the two conflict."""
    sig_lo, sig_hi, sig_stop = 0.0, 1.0, 1.0
    for m in members:
        arm = arms[m.robot_id]
        a = _a_max(arm)
        v = _v_last(m)
        v_max = np.asarray(arm.v_max, dtype=np.float64)
        lo = np.maximum(v * dt_s - a * dt_s * dt_s, -v_max * dt_s)
        hi = np.minimum(v * dt_s + a * dt_s * dt_s, v_max * dt_s)
        d0 = q_zero[m.robot_id] - m.q_last
        e = q_anchor[m.robot_id] - q_zero[m.robot_id]
        flat = np.abs(e) <= 1e-12
        if np.any(flat & ((d0 < lo - 1e-9) | (d0 > hi + 1e-9))):
            return 1.0, 0.0  # a joint the object's step does not move must change its speed too much
        with np.errstate(divide="ignore", invalid="ignore"):
            b1 = np.where(flat, -np.inf, (lo - d0) / np.where(flat, 1.0, e))
            b2 = np.where(flat, np.inf, (hi - d0) / np.where(flat, 1.0, e))
        lower = np.where(e > 0.0, b1, b2)
        upper = np.where(e > 0.0, b2, b1)
        lower = np.where(flat, -np.inf, lower)
        upper = np.where(flat, np.inf, upper)
        sig_lo = max(sig_lo, float(np.max(lower)))
        sig_hi = min(sig_hi, float(np.min(upper)))
        if stop_at_anchor:
            moving = ~flat
            if moving.any():
                v_stop = stopping_speed(np.abs(e), a, dt_s)
                with np.errstate(divide="ignore", invalid="ignore"):
                    cap = np.where(moving, v_stop * dt_s / np.where(moving, np.abs(e), 1.0), np.inf)
                sig_stop = min(sig_stop, float(np.min(cap)))
    # the stopping rule yields where it conflicts with the deceleration limit (the target slowed down faster
    # than the arms can, e.g. the operator's speed scale dropped): decelerate as hard as allowed toward it
    return sig_lo, min(sig_hi, max(sig_stop, sig_lo))


def brake_together(
    members: Sequence[CoupledArm], arms: Mapping[str, ArmModel], dt_s: float, holder_ids: Set[str]
) -> tuple[dict[str, Array], Array]:
    """The coupled arms' next braking commands (6,) [rad] and the object's pose (4, 4) at the first one's.
    The other members that hold the object (``holder_ids``) put it there too (their IK); an open gripper
    sliding along its normal keeps its own joint-space stop (its slide cannot stop dead either)."""
    paths = coupled_braking_paths(
        [m.q_last for m in members],
        [_v_last(m) for m in members],
        [_a_max(arms[m.robot_id]) for m in members],
        dt_s,
    )
    commands = {
        m.robot_id: (p[0].copy() if p.shape[0] else m.q_last.copy()) for m, p in zip(members, paths, strict=True)
    }
    first = members[0]
    T = np.asarray(
        arms[first.robot_id].object_pose(commands[first.robot_id], first.T_tool_object), dtype=np.float64
    )
    if len(members) > 1:
        # one object: the others put it where the first member's stop puts it (their IK there, nearest their
        # own braking command; each arm's joint-space stop alone would part the grippers by millimetres)
        rest = [
            m
            for m in members[1:]
            if m.robot_id in holder_ids and not np.array_equal(commands[m.robot_id], m.q_last)
        ]
        if rest:
            solved = _solve(
                [dataclasses.replace(m, q_last=commands[m.robot_id]) for m in rest], T, arms, validate_target=False
            )
            for m in rest:
                q = solved.get(m.robot_id)
                if q is not None and within_speed_limits(m.q_last, q, arms[m.robot_id].v_max, dt_s):
                    commands[m.robot_id] = q
    return commands, T


def _accel_limited_step(
    members: Sequence[CoupledArm],
    T_now: Array,
    T_goal: Array,
    *,
    arms: Mapping[str, ArmModel],
    guard: CommandGuard,
    comm_period_s: float,
    q_others: Mapping[str, Array],
    holder_ids: Set[str],
    transfer_ids: Set[str],
    fractions: Sequence[float],
) -> CoupledStep:
    """:func:`coupled_step` under acceleration limits (see module)."""
    dt = comm_period_s
    allow_zero = 0.0 in fractions
    first_failure: str | None = None
    reason: str | None = None
    q_anchor: dict[str, Array] | None = None
    s_anchor = 0.0
    for s in fractions:
        if s <= 0.0:
            continue
        solved = _solve_all(members, _pose_at(T_now, T_goal, s), arms, validate_target=s == 1.0)
        if solved is None:
            first_failure = first_failure or "cannot reach the object pose (no IK solution)"
            continue
        # the anchor is a step within the speed limits, as the fractions were without acceleration limits (a
        # larger one can be a wrist flip of the IK, no direction to scale)
        if all(within_speed_limits(m.q_last, solved[m.robot_id], arms[m.robot_id].v_max, dt) for m in members):
            q_anchor, s_anchor = solved, float(s)
            break
        first_failure = first_failure or "cannot follow within the joint speed limits"
    q_zero = _solve_all(members, T_now, arms, validate_target=False)
    if q_zero is None:
        reason = "a coupled arm cannot reach the object pose now (no IK solution)"
    elif q_anchor is None:
        q_anchor, s_anchor = q_zero, 0.0
    if q_zero is not None and q_anchor is not None:
        sig_lo, sig_hi = _fraction_interval(members, q_zero, q_anchor, arms, dt, stop_at_anchor=s_anchor == 1.0)
        if sig_hi < 1.0 - _FRACTION_EPS:
            first_failure = first_failure or "the object's step is limited by the joints' speed or acceleration"
        candidates: list[float] = []
        if sig_lo <= sig_hi + _FRACTION_EPS:
            for sig in (sig_hi, 0.5 * (sig_lo + sig_hi), sig_lo):
                sig = min(max(sig, 0.0), 1.0)
                s = sig * s_anchor
                if (s > 0.0 or allow_zero or s_anchor == 0.0) and all(abs(s - c) > 1e-12 for c in candidates):
                    candidates.append(s)
        reason = "the coupled arms cannot change speed that fast (acceleration limits)"
        for s in candidates:
            T = _pose_at(T_now, T_goal, s)
            solved = (
                q_anchor
                if s == s_anchor
                else (q_zero if s == 0.0 else _solve_all(members, T, arms, validate_target=False))
            )
            if solved is None:
                reason = "a coupled arm cannot reach the object pose (no IK solution)"
                continue
            failed = _check_candidate(
                members, solved, T, T_now, arms, guard, dt, q_others, holder_ids, transfer_ids
            )
            if failed is None:
                return CoupledStep(T, solved, float(s), None, first_failure)
            reason = failed
            first_failure = first_failure or failed
    assert reason is not None
    commands, T_brake = brake_together(members, arms, dt, holder_ids)
    return CoupledStep(T_brake, commands, 0.0, reason, first_failure or reason, braking=True)


def _check_candidate(
    members: Sequence[CoupledArm],
    commands: Mapping[str, Array],
    T: Array,
    T_now: Array,
    arms: Mapping[str, ArmModel],
    guard: CommandGuard,
    dt_s: float,
    q_others: Mapping[str, Array],
    holder_ids: Set[str],
    transfer_ids: Set[str],
) -> str | None:
    """Why the members' ``commands`` with the object at ``T`` are not feasible (None: they are): the exact
    speed limits, then the guard with the acceleration limits and the members' common braking path."""
    for m in members:
        if not within_speed_limits(m.q_last, commands[m.robot_id], arms[m.robot_id].v_max, dt_s):
            return f"{m.robot_id} cannot follow within its joint speed limits"
    velocities = [(commands[m.robot_id] - m.q_last) / dt_s for m in members]
    paths = coupled_braking_paths(
        [commands[m.robot_id] for m in members], velocities, [_a_max(arms[m.robot_id]) for m in members], dt_s
    )
    for m, path in zip(members, paths, strict=True):
        others = {**q_others, **{k: v for k, v in commands.items() if k != m.robot_id}}
        verdict = guard.check(
            m.robot_id,
            m.q_last,
            commands[m.robot_id],
            q_others=others,
            T_world_object=T,
            holder_ids=holder_ids,
            transfer_ids=transfer_ids,
            v_last=_v_last(m),
            braking=path,
            log=False,
            report_distance=False,
        )
        if not verdict.accepted:
            return verdict.reason or f"{m.robot_id}: refused by the guard"
    if float(np.max(np.abs(T - T_now))) > 0.0:
        return guard.line_of_sight_clear_of_others(
            q_others, T_world_object_from=T_now, T_world_object_to=T, holder_ids=holder_ids
        )
    return None
