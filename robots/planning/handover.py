"""The handover state machine: the task moves from the holding arm to another (§G, beyond the paper).

Phases (the ``transfer.phase`` of the state messages)::

    NONE ─▶ APPROACH ─▶ GRASP ─▶ RELEASE ─▶ RETREAT ─▶ NONE (active = the incoming arm)

- APPROACH: the incoming arm moves in joint space (speed-limited straight joint line) to the IK of its
  pre-grasp (the tool ``standoff`` back along the face normal from the chosen grasp, object's pose now),
  then straight along the face normal to the grasp (IK per tick, ``approach_speed`` [m/s], the last
  ``contact_distance`` at ``contact_speed``). During that Cartesian leg it is coupled to the object
  (:mod:`robots.planning.coupled_motion`).
- GRASP: the incoming gripper closes; once it reports CLOSED both arms hold, and follow the object
  together for ``both_hold_s`` (two communication periods by default: one command with both holding, one
  feedback confirming it; the paper's T_s was not a gripper or controller need).
- RELEASE: the outgoing gripper opens (only now: the object is never released before the other arm's gripper
  reports CLOSED); wait for OPEN.
- RETREAT: the outgoing arm backs off along its face normal, still coupled to the object, until its open jaws
  are ``retreat_clearance`` from the grasp (off the face); then the transfer ends and it leaves as an idle
  arm (guard-checked, no longer coupled to the object: an outgoing arm near a limit no longer holds the
  operator while it backs off the whole standoff). A retreat that makes no progress for ``stall_timeout_s``
  (sliding back along the normal is blocked, e.g. a wrist next to an obstacle while the object moves) ends
  the transfer where the arm is: its gripper is open and off the object, so it becomes an idle arm and leaves
  on a planned path (the idle planner's escape rule lets it out of any margin it is in); waiting for the
  straight line could hold the object forever.

Throughout, the operator keeps driving the object as long as every arm coupled to it can follow; otherwise the
object is held still and :attr:`HandoverStep.hold_reason` says why.

Abort (:meth:`Handover.abort`): allowed until the outgoing gripper starts opening. In the joint leg of
APPROACH the incoming arm just stops being part of a transfer; in the Cartesian leg it retreats along its
normal; in GRASP it opens again, waits for OPEN and retreats. The current holder keeps the object all
along: an abort never leaves zero holders, and after RELEASE started there is no abort.
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from robots.geometry.se3 import pose_inverse, poses_differ, translation
from robots.kinematics.gripper_state import GripperState
from robots.planning.arm_ik import approach_branch
from robots.planning.coupled_motion import CoupledArm, CoupledStep, coupled_step
from robots.planning.joint_acceleration import accel_limited_step, stopping_speed
from robots.planning.joint_motion import joint_step
from robots.planning.path_timing import commands_joining_plan

if TYPE_CHECKING:
    from config.schema import CellConfig
    from robots.kinematics.arm_model import ArmModel
    from robots.safety.command_guard import CommandGuard

Array = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)

BLOCKING_APPROACH_ABORT_S = 0.3
"""An approach sliding along the face normal that has made no progress this long [s] while it is what stops
the object (the object's next step would bring a margin, e.g. the camera's line of sight that moves with the
object, onto the incoming gripper) aborts, instead of after the ``stall_timeout_s`` (2 s) an approach gets
otherwise: it holds the operator meanwhile, and the next plan chooses again with the arm out of the way
(bench_service's sway: the operator held 2.1 s → 1.2 s)."""


_REACHED_RAD = 1e-9
"""The joint leg is done when the command equals the pre-grasp IK to this [rad]."""


@dataclass(frozen=True)
class HandoverMotion:
    """The speeds and times of a cell's handovers (the one derivation of them from the cell file: the controller
    builds its :class:`Handover` from it, the feasibility oracle times its chains with it)."""

    standoff_m: float
    """Pre-grasp distance along the face normal [m] (``object.pregrasp_standoff``)."""
    approach_speed_mps: float
    """Straight leg's speed [m/s] (``planning.approach_speed``)."""
    contact_speed_mps: float
    """Its last ``contact_distance_m`` at this [m/s] (at most the approach speed)."""
    contact_distance_m: float
    both_hold_s: float
    """Both grippers hold before the outgoing one opens [s] (``planning.both_hold_s``; default 2·T_c)."""
    retreat_clearance_m: float
    """The retreat ends this far from the grasp [m] (default ``grasp_depth`` + 10 mm, at most the standoff)."""

    @classmethod
    def of_cell(cls, cell: CellConfig) -> HandoverMotion:
        p = cell.method.planning
        standoff = cell.object.pregrasp_standoff
        return cls(
            standoff_m=standoff,
            approach_speed_mps=p.approach_speed,
            contact_speed_mps=min(p.contact_speed, p.approach_speed),
            contact_distance_m=min(p.contact_distance, standoff),
            both_hold_s=2.0 * cell.method.timing.comm_period_s if p.both_hold_s is None else p.both_hold_s,
            retreat_clearance_m=min(
                standoff, cell.object.grasp_depth + 0.01 if p.retreat_clearance is None else p.retreat_clearance
            ),
        )

    @property
    def approach_leg_s(self) -> float:
        """The straight leg, pre-grasp → grasp [s]."""
        fast_m = self.standoff_m - self.contact_distance_m
        return fast_m / self.approach_speed_mps + self.contact_distance_m / self.contact_speed_mps

    @property
    def retreat_leg_s(self) -> float:
        """The retreat, grasp → ``retreat_clearance_m`` [s] (coupled to the object all along)."""
        return self.retreat_clearance_m / self.approach_speed_mps


MEET_MARGIN_S = 0.5
"""An approach heading for the chain plan's predicted meeting pose gives up this long after the object was
predicted there [s] (robots.selection.chain_lookahead)."""


class HandoverPhase(enum.StrEnum):
    NONE = "none"
    APPROACH = "approach"
    GRASP = "grasp"
    RELEASE = "release"
    RETREAT = "retreat"


@dataclass(frozen=True)
class TransferState:
    """What the operator sees of a transfer."""

    phase: HandoverPhase = HandoverPhase.NONE
    from_id: str | None = None
    """The arm giving the object away."""
    to_id: str | None = None
    """The arm taking it over."""
    grasp: int | None = None
    """The incoming arm's grasp (index into ``robots.kinematics.cube_grasps.grasp_table``)."""
    aborted: bool = False
    """The transfer is being undone (the incoming arm backs off; ``from_id`` keeps the object)."""
    reason: str | None = None
    """Why it was aborted, or what it waits for."""


@dataclass(frozen=True)
class HandoverStep:
    """One tick of a handover."""

    commands: dict[str, Array]
    """(6,) commands of the two arms of the transfer [rad] (guard-checked)."""
    gripper_closed: dict[str, bool]
    """Commanded gripper state of both arms."""
    T_world_object: Array
    """(4, 4) where the object is after this tick (FK of the primary holder's command)."""
    holders: frozenset[str]
    """Arms whose gripper holds the object now (never empty)."""
    hold_reason: str | None
    """Why the object is held still this tick (None when it followed the operator)."""
    state: TransferState = field(default_factory=TransferState)
    finished: bool = False
    """The transfer is over; ``active_id`` is who holds the object now."""
    active_id: str | None = None
    """The holder after this tick (the incoming arm once a transfer completes)."""


class Handover:
    """One transfer of the object from ``from_id`` (holding it with ``from_grasp``) to ``to_id`` at ``grasp``.

    Args:
        from_id, to_id: the outgoing and incoming robot ids.
        grasp: the incoming arm's grasp (index into ``robots.kinematics.cube_grasps.grasp_table``).
        T_object_tool_to: (4, 4) that grasp's tool pose in the object frame.
        from_grasp: the outgoing arm's grasp; T_object_tool_from: (4, 4) its tool pose in the object frame.
        standoff_m: pre-grasp distance along the face normal [m] (``object.pregrasp_standoff``).
        start_time_s: when it starts [s].
        approach_speed_mps: speed of the straight approach and retreat along the normal [m/s].
        contact_speed_mps, contact_distance_m: the approach's last ``contact_distance_m`` [m] is driven at
            ``contact_speed_mps`` [m/s] (None: ``approach_speed_mps`` all the way).
        retreat_clearance_m: the retreat ends this far from the grasp [m] (None: the whole ``standoff_m``).
        grasp_timeout_s: the incoming gripper must report CLOSED within this after the close command [s],
            else the transfer aborts.
        both_hold_s: both arms hold and follow together at least this long before the release [s].
        stall_timeout_s: an APPROACH that makes no progress (guard refusals, IK, speed) this long aborts [s].
        approach_path: (m, 6) the worker's planned joint leg to the pre-grasp [rad], or None.
        slide_accel_mps2: the straight legs' speed along the normal changes by at most this [m/s²]
            (acceleration limits; inf: it jumps to the approach speed and drops to the contact speed at once).
        branch_ref: (6,) joints [rad] on the IK branch the approach must end on (the selection's chain plan),
            or None: the branch nearest the arm's joints.
        branch_ref_pose: (4, 4) the object's predicted pose where ``branch_ref`` grasps it: while the pose now
            is out of that branch's reach, the joint leg heads for the pre-grasp there.
        branch_ref_time_s: when the object is predicted there [s]; still heading there ``MEET_MARGIN_S`` after
            it, the transfer aborts (the operator went elsewhere).
    """

    def __init__(
        self,
        from_id: str,
        to_id: str,
        grasp: int,
        *,
        T_object_tool_to: npt.ArrayLike,
        from_grasp: int,
        T_object_tool_from: npt.ArrayLike,
        standoff_m: float,
        start_time_s: float,
        approach_speed_mps: float = 0.1,
        contact_speed_mps: float | None = None,
        contact_distance_m: float = 0.0,
        retreat_clearance_m: float | None = None,
        grasp_timeout_s: float = 2.0,
        both_hold_s: float = 0.144,
        stall_timeout_s: float = 2.0,
        approach_path: npt.ArrayLike | None = None,
        branch_ref: npt.ArrayLike | None = None,
        branch_ref_pose: npt.ArrayLike | None = None,
        branch_ref_time_s: float | None = None,
        slide_accel_mps2: float = math.inf,
    ) -> None:
        if from_id == to_id:
            raise ValueError(f"a handover needs two different arms, got {from_id!r} twice")
        if not standoff_m > 0.0 or not approach_speed_mps > 0.0:
            raise ValueError("standoff_m and approach_speed_mps must be positive")
        self.from_id = from_id
        self.to_id = to_id
        self.grasp = grasp
        self.from_grasp = from_grasp
        self._T_object_tool_to = np.asarray(T_object_tool_to, dtype=np.float64)
        self._T_object_tool_from = np.asarray(T_object_tool_from, dtype=np.float64)
        self.standoff_m = float(standoff_m)
        self.approach_speed_mps = float(approach_speed_mps)
        self.contact_speed_mps = self.approach_speed_mps if contact_speed_mps is None else float(contact_speed_mps)
        self.contact_distance_m = float(contact_distance_m)
        self.retreat_clearance_m = (
            self.standoff_m if retreat_clearance_m is None else min(float(retreat_clearance_m), self.standoff_m)
        )
        if not self.contact_speed_mps > 0.0 or self.contact_distance_m < 0.0 or not self.retreat_clearance_m > 0.0:
            raise ValueError("contact_speed_mps and retreat_clearance_m must be positive, contact_distance_m ≥ 0")
        self.grasp_timeout_s = float(grasp_timeout_s)
        self.both_hold_s = float(both_hold_s)
        self.stall_timeout_s = float(stall_timeout_s)
        if not slide_accel_mps2 > 0.0:
            raise ValueError("slide_accel_mps2 must be positive [m/s²]")
        self.slide_accel_mps2 = float(slide_accel_mps2)
        self._slide_mps = 0.0
        """Speed of the moving gripper along its normal at its last accepted step [m/s]."""
        self._progress_s = start_time_s
        self.phase = HandoverPhase.APPROACH
        self.cartesian = False
        """APPROACH: False in the joint leg, True on the straight leg along the normal."""
        self.offset_m = self.standoff_m
        """Distance of the moving gripper (incoming: APPROACH, retreating: RETREAT) from its grasp [m]."""
        self.aborted = False
        self.abort_reason: str | None = None
        self._phase_since_s = start_time_s
        self._both_closed_since_s: float | None = None
        self._release_wait: str | None = None
        """Why the release waits (the outgoing gripper's open fingers would be inside a margin), or None."""
        self._gripper_closed = {from_id: True, to_id: False}
        self._approach_waypoints = None if approach_path is None else np.asarray(approach_path, dtype=np.float64)
        """(m, 6) planned joint leg to the pre-grasp [rad] (robots.planning.approach_path), or None."""
        self._branch_ref = None if branch_ref is None else np.asarray(branch_ref, dtype=np.float64)
        """(6,) joints on the IK branch to approach on (the selection's plan), or None: the nearest branch."""
        self._branch_ref_pose = None if branch_ref_pose is None else np.asarray(branch_ref_pose, dtype=np.float64)
        self._meet_by_s = None if branch_ref_time_s is None else float(branch_ref_time_s) + MEET_MARGIN_S
        self._approach_commands: Array | None = None
        self._approach_index = 0
        self._tool_object_memo: dict[tuple[str, float], Array] = {}
        logger.info(
            "handover %s → %s (grasp %d) started%s",
            from_id,
            to_id,
            grasp,
            ""
            if self._approach_waypoints is None
            else f" on a planned path of {len(self._approach_waypoints)} waypoints",
        )

    # ------------------------------------------------------------------------------------------------------

    @property
    def planned_branch(self) -> bool:
        """The approach follows the selection's chain plan (``branch_ref``): an evaluation on another branch
        saying "unreachable" is not a reason to undo it (the plan found this one reachable; a blocked approach
        still aborts after ``stall_timeout_s``)."""
        return self._branch_ref is not None

    @property
    def can_abort(self) -> bool:
        """True until the outgoing gripper is told to open."""
        return not self.aborted and self.phase in (HandoverPhase.APPROACH, HandoverPhase.GRASP)

    def abort(self, reason: str, time_s: float) -> bool:
        """Undo the transfer (see module); False (and nothing changes) when it is too late to abort."""
        if not self.can_abort:
            return False
        self.aborted = True
        self.abort_reason = reason
        logger.warning("handover %s → %s aborted in %s: %s", self.from_id, self.to_id, self.phase, reason)
        if self.phase is HandoverPhase.APPROACH:
            if self.cartesian:
                self._enter(HandoverPhase.RETREAT, time_s)
            else:
                self._enter(HandoverPhase.NONE, time_s)
        else:  # GRASP: open the incoming gripper again, then retreat it
            self._gripper_closed[self.to_id] = False
            self._enter(HandoverPhase.RELEASE, time_s)
        return True

    def _offset_of(self, robot_id: str, q: Array, T_world_object: Array, arms: Mapping[str, ArmModel]) -> float:
        """How far ``robot_id``'s tool at ``q`` (6,) [rad] is backed off its grasp along the face normal [m], the
        object at ``T_world_object`` (4, 4). With T_og the grasp,
        ``T_wo⁻¹·FK·T_og⁻¹ = T_og·trans(0, 0, −d)·T_og⁻¹``, whose translation is ``R_og·(0, 0, −d)``."""
        T_object_tool = self._T_object_tool_to if robot_id == self.to_id else self._T_object_tool_from
        T_if_grasped = np.asarray(
            arms[robot_id].object_pose(q, self._T_tool_object(robot_id, 0.0)), dtype=np.float64
        )
        M = pose_inverse(T_world_object) @ T_if_grasped
        return float(-(T_object_tool[:3, :3].T @ M[:3, 3])[2])

    def stop_slide(self) -> None:
        """The moving gripper's slide along its normal ramps up again from rest (the arms braked)."""
        self._slide_mps = 0.0

    def _enter(self, phase: HandoverPhase, time_s: float) -> None:
        logger.info("handover %s → %s: %s → %s", self.from_id, self.to_id, self.phase, phase)
        self.phase = phase
        self._phase_since_s = time_s

    @property
    def releasing_id(self) -> str:
        """The arm that opens in RELEASE and backs off in RETREAT (the incoming one when aborted)."""
        return self.to_id if self.aborted else self.from_id

    @property
    def keeping_id(self) -> str:
        """The arm that keeps the object at the end."""
        return self.from_id if self.aborted else self.to_id

    def state(self, reason: str | None = None) -> TransferState:
        return TransferState(
            self.phase, self.from_id, self.to_id, self.grasp, self.aborted, self.abort_reason or reason
        )

    def holders(self, gripper_states: Mapping[str, GripperState]) -> frozenset[str]:
        """Arms whose gripper is commanded closed (and reports CLOSED, for the incoming arm)."""
        held = {self.from_id} if self._gripper_closed[self.from_id] else set()
        if self._gripper_closed[self.to_id] and gripper_states.get(self.to_id) == GripperState.CLOSED:
            held.add(self.to_id)
        if not held:  # the outgoing arm only opens after the incoming one reported CLOSED
            raise AssertionError("handover reached zero holders")  # pragma: no cover - guarded by the phases
        return frozenset(held)

    def tool_object(self, robot_id: str, offset_m: float) -> Array:
        """(4, 4) the object in ``robot_id``'s tool frame with the tool backed off ``offset_m`` [m] along its
        face normal (read-only)."""
        return self._T_tool_object(robot_id, offset_m)

    def _T_tool_object(self, robot_id: str, offset_m: float) -> Array:
        """The object in ``robot_id``'s tool frame, the tool backed off ``offset_m`` along −z_tool (read-only;
        the last few are kept: a tick asks for the same offsets several times)."""
        key = (robot_id, float(offset_m))
        T = self._tool_object_memo.get(key)
        if T is None:
            T_object_tool = self._T_object_tool_to if robot_id == self.to_id else self._T_object_tool_from
            T = pose_inverse(T_object_tool @ translation(0.0, 0.0, -offset_m))
            T.flags.writeable = False
            if len(self._tool_object_memo) >= 16:
                del self._tool_object_memo[next(iter(self._tool_object_memo))]
            self._tool_object_memo[key] = T
        return T

    # ------------------------------------------------------------------------------------------------------

    def step(
        self,
        *,
        time_s: float,
        gripper_states: Mapping[str, GripperState],
        T_world_object: Array,
        T_world_target: Array,
        last_commands: Mapping[str, Array],
        arms: Mapping[str, ArmModel],
        guard: CommandGuard,
        comm_period_s: float,
        target_hold_reason: str | None = None,
        last_velocities: Mapping[str, Array] | None = None,
    ) -> HandoverStep:
        """One tick: phase transitions from the grippers' reports, then the motion of both arms.

        Args:
            time_s: now [s].
            gripper_states: reported state per robot ("open", "closing", "closed", "opening", "unknown").
            T_world_object: (4, 4) the object's pose now.
            T_world_target: (4, 4) the operator's target (pass ``T_world_object`` to keep the object still).
            last_commands: every arm's last accepted command (6,) [rad].
            arms, guard, comm_period_s: models, the command guard and T_c [s].
            target_hold_reason: why the object must not follow the operator (an operator or selection hold).
            last_velocities: every arm's commanded joint velocity (6,) [rad/s] (None: at rest), for the
                acceleration limits.
        """
        f, t = self.from_id, self.to_id
        release_blocked = None
        if self.phase is HandoverPhase.GRASP and not self.aborted:
            release_blocked = guard.open_jaws_clear(
                f, np.asarray(last_commands[f], dtype=np.float64), T_world_object=T_world_object
            )
        self._transitions(time_s, gripper_states, release_blocked=release_blocked)
        q_from = np.asarray(last_commands[f], dtype=np.float64)
        q_to = np.asarray(last_commands[t], dtype=np.float64)
        vel = {} if last_velocities is None else last_velocities
        v_from = vel.get(f)
        v_to = vel.get(t)
        others = {k: np.asarray(v) for k, v in last_commands.items() if k not in (f, t)}
        transfer_ids = frozenset((f, t))
        hold_reason = target_hold_reason
        target = T_world_object if target_hold_reason is not None else T_world_target
        T_obj = np.asarray(T_world_object, dtype=np.float64)
        holders = self.holders(gripper_states)
        commands = {f: q_from, t: q_to}

        if self.phase is HandoverPhase.NONE:  # aborted in the joint leg: nothing to undo
            return self._finish(time_s, commands, T_obj, holders, hold_reason, arms)

        if self.phase is HandoverPhase.APPROACH and not self.cartesian:
            # the holder follows the operator alone; the incoming arm chases the pre-grasp in joint space
            alone = coupled_step(
                [CoupledArm(f, self._T_tool_object(f, 0.0), q_from, v_last=v_from)],
                T_obj,
                target,
                arms=arms,
                guard=guard,
                comm_period_s=comm_period_s,
                q_others={**others, t: q_to},
                holder_ids=holders,
                transfer_ids=transfer_ids,
            )
            T_obj = alone.T_world_object
            commands[f] = alone.commands[f]
            hold_reason = hold_reason or alone.reason
            # the pre-grasp on an IK branch that covers the whole straight leg to the grasp
            legs = np.linspace(self.standoff_m, 0.0, 9)
            q_ref = q_to if self._branch_ref is None else self._branch_ref
            T_legs = np.stack([self._T_tool_object(t, d) for d in legs])
            path = approach_branch(arms[t], T_obj, T_legs, q_ref)
            ahead = False  # heading for the planned meeting pose, not the object's pose now
            if path is None and self._branch_ref is not None and self._branch_ref_pose is not None:
                path = approach_branch(arms[t], self._branch_ref_pose, T_legs, self._branch_ref)
                ahead = path is not None
                if ahead and self._meet_by_s is not None and time_s > self._meet_by_s:
                    self.abort(f"the object did not come where {t}'s planned grasp expected it", time_s)
                    return self.step_result(commands, T_obj, gripper_states, hold_reason)
            if path is None:
                self.abort(f"{t} cannot reach its grasp along the face normal", time_s)
                return self.step_result(commands, T_obj, gripper_states, hold_reason)
            q_pre = path[0]
            a_to = getattr(arms[t], "a_max", None)
            limited = a_to is not None and bool(np.isfinite(a_to).any())
            planned = self._planned_command(
                q_to,
                arms[t].v_max,
                comm_period_s,
                v_last=v_to if limited else None,
                a_max=a_to if limited else None,
            )
            q_next = planned if planned is not None else joint_step(q_to, q_pre, arms[t].v_max, comm_period_s)
            if planned is None and a_to is not None and limited:
                # chase it at the acceleration limits, arriving at the pre-grasp at rest
                q_next = accel_limited_step(
                    q_to, np.zeros(6) if v_to is None else v_to, q_next, q_pre, arms[t].v_max, a_to, comm_period_s
                )
            verdict = guard.check(
                t,
                q_to,
                q_next,
                q_others={**others, f: commands[f]},
                T_world_object=T_obj,
                holder_ids=holders,
                transfer_ids=transfer_ids,
                v_last=v_to,
                report_distance=False,
            )
            commands[t] = verdict.q_command
            if verdict.accepted:
                self._progress_s = time_s
                if planned is not None:
                    self._approach_index += 1
            elif self._stalled(time_s, verdict.reason):
                return self.step_result(commands, T_obj, gripper_states, hold_reason)
            if verdict.accepted and not ahead and np.max(np.abs(verdict.q_command - q_pre)) <= _REACHED_RAD:
                self.cartesian = True
                self.offset_m = self.standoff_m
            return self.step_result(commands, T_obj, gripper_states, hold_reason, wait=verdict.reason)

        # every other phase: the arms on the object move with it; the moving gripper slides along its normal
        slide = 0.0
        if self.phase is HandoverPhase.APPROACH:
            moving = t
            new_offset, slide = self._approach_offset_after(comm_period_s)
        elif self.phase is HandoverPhase.RETREAT:
            moving = self.releasing_id
            slide = min(self.approach_speed_mps, self._slide_mps + self.slide_accel_mps2 * comm_period_s)
            new_offset = min(self.retreat_clearance_m, self.offset_m + slide * comm_period_s)
        else:
            moving, new_offset = t, 0.0
        offsets = {f: 0.0, t: 0.0}
        offsets[moving] = self.offset_m if self.phase in (HandoverPhase.APPROACH, HandoverPhase.RETREAT) else 0.0
        res: CoupledStep | None = None
        blocked: str | None = None  # why the moving gripper could not slide this tick (the stall's reason)
        for off in (new_offset, offsets[moving]) if new_offset != offsets[moving] else (new_offset,):
            trial = {**offsets, moving: off}
            # the arm that does not slide first: a coupled stop puts the object where its brake puts it
            order = (t, f) if moving == f else (f, t)
            members = [
                CoupledArm(r, self._T_tool_object(r, trial[r]), commands[r], v_last=vel.get(r)) for r in order
            ]
            res = coupled_step(
                members,
                T_obj,
                target,
                arms=arms,
                guard=guard,
                comm_period_s=comm_period_s,
                q_others=others,
                holder_ids=holders,
                transfer_ids=transfer_ids,
                fractions=(1.0, 0.5, 0.25, 0.125, 0.0625, 0.0),
            )
            if res.reason is None:
                if off != self.offset_m:
                    self._progress_s = time_s
                self.offset_m = off
                self._slide_mps = slide if off == new_offset else 0.0
                break
            blocked = blocked or res.reason
        assert res is not None
        if res.reason is not None:
            hold_reason = hold_reason or res.reason
            self._slide_mps = 0.0  # no slide this tick (the arms brake): it ramps up again from rest
            if (
                res.braking
                and moving not in holders
                and self.phase in (HandoverPhase.APPROACH, HandoverPhase.RETREAT)
            ):
                # the open gripper's stop went on along its normal: the slide continues from where it got to
                off = self._offset_of(moving, res.commands[moving], res.T_world_object, arms)
                self.offset_m = min(max(off, 0.0), self.standoff_m)
        elif res.fraction == 0.0 and target_hold_reason is None and poses_differ(T_obj, target, tol=1e-9):
            hold_reason = res.limited_by or "the arms on the object cannot follow the target"
        T_obj = res.T_world_object
        commands.update(res.commands)
        if self.phase is HandoverPhase.APPROACH and self.offset_m > 0.0:
            # the incoming gripper, coupled to the object on its slide, is what stops the object (a margin at
            # it): it holds the operator too, so it gives up sooner (BLOCKING_APPROACH_ABORT_S)
            # what stops the object: a refusal, or a step limited to nothing (the slide's own progress is
            # checked below)
            why = res.reason or (res.limited_by if res.fraction == 0.0 else None)
            if (
                why is not None
                and why.startswith(f"{t}:")
                and time_s - self._progress_s >= BLOCKING_APPROACH_ABORT_S
                and self.can_abort
            ):
                self.abort(f"approach blocks the object: {why}", time_s)
            else:
                self._stalled(
                    time_s,
                    blocked or res.reason or res.limited_by or "the approach along the face normal is blocked",
                )
        if self.phase is HandoverPhase.APPROACH and self.offset_m <= 0.0:
            self._gripper_closed[t] = True
            self._enter(HandoverPhase.GRASP, time_s)
        elif self.phase is HandoverPhase.RETREAT and (
            self.offset_m >= self.retreat_clearance_m or self._retreat_stalled(time_s, blocked or res.reason)
        ):
            self._enter(HandoverPhase.NONE, time_s)
            return self._finish(time_s, commands, T_obj, self.holders(gripper_states), hold_reason, arms)
        return self.step_result(commands, T_obj, gripper_states, hold_reason)

    def _approach_offset_after(self, dt_s: float) -> tuple[float, float]:
        """The incoming gripper's distance from its grasp [m] after ``dt_s`` [s] more of the straight leg, and
        its speed [m/s]: ``approach_speed`` down to ``contact_distance``, ``contact_speed`` from there
        (piecewise exact). With a finite ``slide_accel_mps2`` (a) the speed ramps up by a·dt per step, slows
        down ahead of the contact distance, ``v ≤ √(v_contact² + 2a·(offset − contact_distance))``, and comes
        to rest on the grasp (``v ≤ stopping_speed(offset, a)``)."""
        a = self.slide_accel_mps2
        if math.isfinite(a):
            over = self.offset_m - self.contact_distance_m
            v_cap = self.approach_speed_mps if over > 0.0 else self.contact_speed_mps
            v_cap = min(v_cap, math.sqrt(self.contact_speed_mps**2 + 2.0 * a * max(0.0, over)))
            # and it arrives on the grasp at rest: a stop from this speed ends on it, not inside the cube
            v_cap = min(v_cap, float(stopping_speed(np.array([self.offset_m]), np.array([a]), dt_s)[0]))
            v = min(v_cap, self._slide_mps + a * dt_s)
            return max(0.0, self.offset_m - v * dt_s), v
        fast_m = max(0.0, self.offset_m - self.contact_distance_m)
        fast_step_m = min(fast_m, self.approach_speed_mps * dt_s)
        left_s = dt_s - fast_step_m / self.approach_speed_mps
        slow_step_m = self.contact_speed_mps * left_s
        return max(0.0, self.offset_m - fast_step_m - slow_step_m), (fast_step_m + slow_step_m) / dt_s

    def _planned_command(
        self,
        q_to: Array,
        v_max: Array,
        comm_period_s: float,
        *,
        v_last: Array | None = None,
        a_max: Array | None = None,
    ) -> Array | None:
        """The next per-tick command along the planned joint leg, None when there is none (left). With
        acceleration limits the arm brakes to rest first, and each segment runs from rest to rest."""
        W = self._approach_waypoints
        if W is None:
            return None
        if self._approach_commands is None:
            commands = commands_joining_plan(q_to, W, v_max, comm_period_s, v_last=v_last, a_max=a_max)
            if commands is None:
                logger.info("%s: planned approach does not start where the arm is; straight line", self.to_id)
                self._approach_waypoints = None
                return None
            self._approach_commands = commands
            self._approach_index = 0
        if self._approach_index >= self._approach_commands.shape[0]:
            self._approach_waypoints = None  # done: the straight line chases the (moving) pre-grasp from here
            return None
        return np.asarray(self._approach_commands[self._approach_index], dtype=np.float64)

    def _retreat_stalled(self, time_s: float, reason: str | None) -> bool:
        """A RETREAT without progress for ``stall_timeout_s`` (see module); True when it ends here."""
        if time_s - max(self._progress_s, self._phase_since_s) <= self.stall_timeout_s:
            return False
        logger.warning(
            "handover %s → %s: %s's retreat blocked for %.1f s at %.0f mm from its grasp (%s); it leaves as an "
            "idle arm",
            self.from_id,
            self.to_id,
            self.releasing_id,
            self.stall_timeout_s,
            1000.0 * self.offset_m,
            reason,
        )
        return True

    def _stalled(self, time_s: float, reason: str | None) -> bool:
        """Abort an APPROACH without progress for ``stall_timeout_s``; True when it aborted."""
        if self.phase is HandoverPhase.APPROACH and time_s - self._progress_s > self.stall_timeout_s:
            return self.abort(f"approach blocked for {self.stall_timeout_s:.1f} s: {reason}", time_s)
        return False

    def _transitions(
        self, time_s: float, gripper_states: Mapping[str, GripperState], *, release_blocked: str | None = None
    ) -> None:
        """Phase changes driven by the grippers' reports and the clock. ``release_blocked``: why the outgoing
        gripper must not open where it is (its open fingers inside a margin, e.g. the camera's line of
        sight): both arms keep holding and following the object until it can."""
        f, t = self.from_id, self.to_id
        if self.phase is HandoverPhase.GRASP:
            if gripper_states.get(t) == GripperState.CLOSED:
                if self._both_closed_since_s is None:
                    self._both_closed_since_s = time_s
                    logger.info("handover %s → %s: %s closed, both hold", f, t, t)
                if release_blocked is not None:
                    if release_blocked != self._release_wait:
                        logger.info("handover %s → %s: release waits: %s", f, t, release_blocked)
                    self._release_wait = release_blocked
                elif time_s - self._both_closed_since_s >= self.both_hold_s - 1e-9:
                    self._gripper_closed[f] = False  # only now: the other gripper reported CLOSED
                    self._enter(HandoverPhase.RELEASE, time_s)
            elif time_s - self._phase_since_s > self.grasp_timeout_s:
                self.abort(f"{t}'s gripper did not report closed within {self.grasp_timeout_s:.1f} s", time_s)
        elif self.phase is HandoverPhase.RELEASE and gripper_states.get(self.releasing_id) == GripperState.OPEN:
            self.offset_m = 0.0
            self._slide_mps = 0.0
            self._enter(HandoverPhase.RETREAT, time_s)

    def step_result(
        self,
        commands: dict[str, Array],
        T_world_object: Array,
        gripper_states: Mapping[str, GripperState],
        hold_reason: str | None,
        *,
        wait: str | None = None,
    ) -> HandoverStep:
        reason = wait
        if self.phase is HandoverPhase.GRASP:
            reason = reason or f"waiting for {self.to_id}'s gripper to close"
        elif self.phase is HandoverPhase.RELEASE:
            reason = reason or f"waiting for {self.releasing_id}'s gripper to open"
        return HandoverStep(
            commands=commands,
            gripper_closed=dict(self._gripper_closed),
            T_world_object=T_world_object,
            holders=self.holders(gripper_states),
            hold_reason=hold_reason,
            state=self.state(reason),
            finished=False,
            active_id=self.from_id,
        )

    def _finish(
        self,
        time_s: float,
        commands: dict[str, Array],
        T_world_object: Array,
        holders: frozenset[str],
        hold_reason: str | None,
        arms: Mapping[str, ArmModel],
    ) -> HandoverStep:
        keeper = self.keeping_id
        logger.info(
            "handover %s → %s %s at %.3f s: %s holds the object",
            self.from_id,
            self.to_id,
            "aborted" if self.aborted else "done",
            time_s,
            keeper,
        )
        return HandoverStep(
            commands=commands,
            gripper_closed=dict(self._gripper_closed),
            T_world_object=T_world_object,
            holders=frozenset({keeper}),
            hold_reason=hold_reason,
            state=TransferState(HandoverPhase.NONE, reason=self.abort_reason),
            finished=True,
            active_id=keeper,
        )
