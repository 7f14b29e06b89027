"""The cell controller: the pure per-tick logic the service runs every T_c (§G, timing of §V).

Every tick (:meth:`CellController.tick`) it takes the measured joints, the grippers' reports and the
operator's target object pose, and returns one guard-checked joint command and one gripper command per arm,
where the object is, who holds it, and whether (and why) it is held still:

- no transfer: the active arm tracks the target through the IK nearest its last command, one speed- and
  acceleration-limited step per tick (:mod:`robots.planning.coupled_motion`); an unreachable target or a
  refused command holds the object (the arm brakes to rest at its acceleration limits along the stop the
  guard checked, :mod:`robots.planning.joint_acceleration`) with the reason;
- a transfer (:class:`~robots.planning.handover.Handover`) started by :meth:`on_selection` when the
  selection (Eq. (13)) picks another available arm;
- idle arms step toward their idle posture (:mod:`robots.planning.idle_posture`), guard-checked too; along
  the selection worker's planned path (:mod:`robots.planning.idle_path`) when the straight line is blocked.

The object pose reported is the FK of the holding arm's last command with its grasp: it never "teleports".
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.errors import InvalidInputError
from robots.geometry.se3 import pose_inverse
from robots.kinematics.arm_model import rigid_poses
from robots.kinematics.cube_grasps import object_grasps
from robots.kinematics.gripper_state import GripperState
from robots.kinematics.ik_solution import IkSolution
from robots.planning.arm_ik import arm_ik
from robots.planning.coupled_motion import CoupledArm, brake_together, coupled_step
from robots.planning.handover import Handover, HandoverMotion, HandoverPhase, TransferState
from robots.planning.idle_posture import idle_posture
from robots.planning.initial_hold import initial_hold
from robots.planning.joint_acceleration import accel_limited_step, braking_step
from robots.planning.joint_motion import joint_step
from robots.planning.path_timing import commands_joining_plan
from robots.safety.command_guard import CommandGuard
from robots.selection.selection_result import SelectionResult

if TYPE_CHECKING:
    from robots.collision.collision_scene import CollisionScene
    from robots.kinematics.arm_model import ArmModel

Array = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)


HARD_ABORT_REASONS = ("faulted", "disconnected", "unreachable", "no free grasp")
"""Evaluation reasons that abort a running handover (the incoming arm cannot finish it)."""


def _hard_abort_reason(reason: str | None) -> bool:
    """A running transfer is undone only when the incoming arm cannot finish it (faulted, its grasp out of
    reach). Soft reasons do not abort: "cannot take over in time" (Av < 0, Eq. 9), a low index (singularity,
    joint limit, collision risk at the predicted pose) -- the guard already holds the active arm still at a
    margin, so finishing the transfer is the safe way out; the gripper timeout and a blocked approach abort
    inside :class:`Handover`."""
    return reason is not None and reason.startswith(HARD_ABORT_REASONS)


class ControllerError(ValueError):
    """Bad input to the controller (shape, non-finite, unknown robot); nothing changed."""


@dataclass(frozen=True)
class ControllerOutput:
    """What the service sends and shows after one tick."""

    commands: dict[str, Array]
    """(6,) guard-checked joint command per robot [rad]."""
    gripper: dict[str, bool]
    """Commanded gripper state per robot (True: closed)."""
    T_world_object: Array
    """(4, 4) where the object is (FK of the holder's command with its grasp)."""
    held: bool
    """The object is held still (not following the operator)."""
    hold_reason: str | None
    transfer: TransferState
    holders: frozenset[str]
    """Robots whose gripper holds the object (never empty)."""
    active_id: str
    """The robot executing the task."""
    refusals: dict[str, str] = field(default_factory=dict)
    """Guard refusals of this tick by robot id."""


class CellController:
    """Per-tick controller of a cell (see module).

    Args:
        cell: the cell config.
        arms: arm models by robot id (one per ``cell.robots``).
        scene: the collision scene (None: arms only checked against each other).
        approach_speed_mps: handover approach/retreat speed along the face normal [m/s]; None takes the
            cell's ``method.planning.approach_speed`` (as do the grasp and stall timeouts and the idle
            posture's back-off factors and wanted clearance).
    """

    def __init__(
        self,
        cell: CellConfig,
        arms: Mapping[str, ArmModel],
        scene: CollisionScene | None,
        *,
        approach_speed_mps: float | None = None,
    ) -> None:
        self.cell = cell
        self.arms = dict(arms)
        self.scene = scene
        ids = [r.id for r in cell.robots]
        if sorted(ids) != sorted(self.arms):
            raise ControllerError(f"arms {sorted(self.arms)} do not match the cell's robots {ids}")
        self.robot_ids = ids
        self.comm_period_s = cell.method.timing.comm_period_s
        self.standoff_m = cell.object.pregrasp_standoff
        self.planning = cell.method.planning
        self.approach_speed_mps = (
            self.planning.approach_speed if approach_speed_mps is None else float(approach_speed_mps)
        )
        self.guard = CommandGuard.for_cell(cell, self.arms, scene)
        self.handover_motion = HandoverMotion.of_cell(cell)
        """The handovers' speeds and times (approach, contact, both-hold, retreat clearance)."""
        # the same grasps as the evaluator and the collision checks: the TCP grasp_depth inside each face
        self.T_object_tool = object_grasps(cell.object)
        self._T_tool_object_of = [pose_inverse(T) for T in self.T_object_tool]
        """(4, 4) ``T_tool_object`` per grasp (read-only), the inverses the ticks use."""
        for T in self._T_tool_object_of:
            T.flags.writeable = False
        self._home = {r.id: np.array(r.home_q, dtype=np.float64) for r in cell.robots}

        # initial holder and grasp, placed at object.initial_pose by IK (robots.planning.initial_hold)
        start = initial_hold(cell, self.arms)
        holder = cell.object.initial_holder or ids[0]
        if start is None:
            which = "any grasp" if cell.object.initial_grasp is None else f"grasp {cell.object.initial_grasp}"
            raise ControllerError(f"{holder} cannot hold the object at its initial pose with {which}")
        chosen, q0 = start.grasp, start.q.copy()
        self.active_id = holder
        self.grasp: dict[str, int | None] = {rid: None for rid in ids}
        self.grasp[holder] = chosen
        self.initial_q = {rid: (q0.copy() if rid == holder else self._home[rid].copy()) for rid in ids}
        """(6,) where each arm starts [rad]: the holder at its IK, the others at ``home_q``."""
        self._last = {rid: q.copy() for rid, q in self.initial_q.items()}
        self._velocity = {rid: np.zeros(6) for rid in ids}
        """(6,) the commanded joint velocity of each arm's last command [rad/s] (its step over T_c)."""
        self._gripper_closed = {rid: rid == holder for rid in ids}
        self._seeded = False
        self._handover: Handover | None = None
        self._operator_hold: str | None = None
        self._selection_hold: str | None = None
        self._idle_targets: dict[str, Array] = {}
        self._idle_paths: dict[str, tuple[Array, int]] = {}
        """Per idle robot: (per-tick commands (n, 6) [rad] along its planned idle path, next index)."""
        self._last_selection: SelectionResult | None = None
        self._pose_memo: tuple[tuple[str, bytes, bytes], Array] | None = None
        self._ik_memo: tuple[tuple[str, bytes, bytes, bytes], IkSolution] | None = None
        self.T_world_object = self._object_pose()

    # ------------------------------------------------------------------------------------------------------

    def _T_tool_object(self, robot_id: str) -> Array:
        g = self.grasp[robot_id]
        if g is None:
            raise ControllerError(f"{robot_id} holds no grasp")
        return self._T_tool_object_of[g]

    def _object_pose(self) -> Array:
        rid = self.active_id
        return self._object_pose_at(rid, self._last[rid], self._T_tool_object(rid)).copy()

    def _target_ik(self, robot_id: str, T_target: Array) -> IkSolution:
        """The IK of the target nearest the arm's last command. The last one is kept: an operator holding the
        object still sends the same target tick after tick, and the arm, once there, the same command."""
        T_tool_object = self._T_tool_object(robot_id)
        key = (robot_id, T_target.tobytes(), T_tool_object.tobytes(), self._last[robot_id].tobytes())
        if self._ik_memo is not None and self._ik_memo[0] == key:
            return self._ik_memo[1]
        sol = arm_ik(self.arms[robot_id], T_target[None], T_tool_object, self._last[robot_id])
        self._ik_memo = (key, sol)
        return sol

    def _object_pose_at(self, robot_id: str, q: Array, T_tool_object: Array) -> Array:
        """(4, 4) FK of ``robot_id``'s object frame at ``q`` (6,) [rad] (read-only). The last one is kept: the
        next tick's coupled step starts from the pose this tick's command put the object at."""
        key = (robot_id, q.tobytes(), T_tool_object.tobytes())
        if self._pose_memo is not None and self._pose_memo[0] == key:
            return self._pose_memo[1]
        T = np.asarray(self.arms[robot_id].object_pose(q, T_tool_object), dtype=np.float64)
        T.flags.writeable = False
        self._pose_memo = (key, T)
        return T

    @property
    def committed_grasps(self) -> dict[str, int]:
        """Grasp (index into ``cube_grasps.grasp_table``) per robot that holds the object or is taking it over (or
        backing off it)."""
        out = {rid: g for rid, g in self.grasp.items() if g is not None}
        if self._handover is not None:
            out[self._handover.to_id] = self._handover.grasp
        return out

    @property
    def moving(self) -> bool:
        """Some arm's last command has a nonzero joint velocity (it has not come to rest)."""
        return any(v.any() for v in self._velocity.values())

    @property
    def transfer_running(self) -> bool:
        return self._handover is not None

    def hold(self, reason: str) -> None:
        """The operator holds the object still until :meth:`resume`."""
        self._operator_hold = reason or "held by the operator"

    def resume(self) -> None:
        self._operator_hold = None

    def resync(self, robot_id: str, q_measured: npt.ArrayLike) -> None:
        """Continue ``robot_id`` from its measured joints (6,) [rad] instead of its last command.

        For an arm whose commands are not being delivered (faulted, link lost, reconnecting): its real
        joints stop following the commands, so the next command, the collision checks of the other arms
        against it and, for the holder, the object pose must start from where it really is. Bad input raises
        :class:`ControllerError` and changes nothing.
        """
        if robot_id not in self._last:
            raise ControllerError(f"unknown robot {robot_id!r}")
        q = np.asarray(q_measured, dtype=np.float64)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ControllerError(f"{robot_id}: measured q must be 6 finite joints [rad], got {q}")
        self._last[robot_id] = q.copy()
        self._velocity[robot_id] = np.zeros(6)  # not following its commands: where it is, at rest
        self._seeded = True
        if robot_id == self.active_id and self._handover is None:
            self.T_world_object = self._object_pose()

    # ------------------------------------------------------------------------------------------------------

    def on_selection(
        self, result: SelectionResult, *, time_s: float | None = None, computed_for_active: str | None = None
    ) -> None:
        """Take a selection result (every T_s): start a handover, abort one, update idle targets.

        ``computed_for_active``: the active arm of the evaluation's input. A result computed while another arm
        was active (a transfer ended while the worker was evaluating) is ignored: its ``selected`` is a
        decision about a situation that no longer holds (it would hand the object straight back), and the
        next cycle's result comes one T_s later."""
        if computed_for_active is not None and computed_for_active != self.active_id:
            logger.info(
                "selection computed with %s active ignored: %s took over meanwhile",
                computed_for_active,
                self.active_id,
            )
            return
        self._last_selection = result
        now = result.time_s if time_s is None else time_s
        self._selection_hold = None
        if result.selected is None:
            self._selection_hold = result.hold_reason or "no robot can continue safely"
        ho = self._handover
        if ho is not None:
            ev = result.robots.get(ho.to_id)
            planned_reach = ho.planned_branch and ev is not None and ev.reason == "unreachable"
            if ho.can_abort and ev is not None and _hard_abort_reason(ev.reason) and not planned_reach:
                ho.abort(f"{ho.to_id} became unavailable: {ev.reason}", now)
        elif result.selected is not None and result.selected != self.active_id:
            ev = result.robots.get(result.selected)
            if ev is not None and ev.available and ev.grasp is not None:
                from_grasp = self.grasp[self.active_id]
                assert from_grasp is not None
                self._handover = Handover(
                    self.active_id,
                    result.selected,
                    ev.grasp,
                    T_object_tool_to=self.T_object_tool[ev.grasp],
                    from_grasp=from_grasp,
                    T_object_tool_from=self.T_object_tool[from_grasp],
                    standoff_m=self.standoff_m,
                    start_time_s=now,
                    approach_speed_mps=self.approach_speed_mps,
                    contact_speed_mps=min(self.handover_motion.contact_speed_mps, self.approach_speed_mps),
                    contact_distance_m=self.handover_motion.contact_distance_m,
                    retreat_clearance_m=self.handover_motion.retreat_clearance_m,
                    grasp_timeout_s=max(self.planning.grasp_timeout_s, 4.0 * self.cell.gripper.close_time_s),
                    both_hold_s=self.handover_motion.both_hold_s,
                    stall_timeout_s=self.planning.stall_timeout_s,
                    approach_path=ev.approach_path,
                    branch_ref=ev.branch_ref,
                    branch_ref_pose=ev.branch_ref_pose,
                    branch_ref_time_s=ev.branch_ref_time_s,
                    slide_accel_mps2=self._slide_accel_mps2(result.selected),
                )
        self._update_idle_targets(result)

    def _slide_accel_mps2(self, robot_id: str) -> float:
        """The handover's straight legs ramp their speed along the normal at ``approach_speed /
        time_to_speed_s`` of ``robot_id`` [m/s²] (the incoming arm), inf without acceleration limits."""
        robot = next(r for r in self.cell.robots if r.id == robot_id)
        if not robot.acceleration_limits:
            return math.inf
        return self.approach_speed_mps / robot.time_to_speed_s

    def _update_idle_targets(self, result: SelectionResult) -> None:
        active = self.active_id
        seg = np.asarray(self.arms[active].capsule_segments(self._last[active][None]))[0]
        for rid in self.robot_ids:
            in_transfer = self._handover is not None and rid in (self._handover.from_id, self._handover.to_id)
            if rid == active or in_transfer:
                continue
            ev = result.robots.get(rid)
            g = None if ev is None else ev.grasp
            if ev is not None and ev.idle_path is not None:
                self._follow_idle_path(rid, np.asarray(ev.idle_path, dtype=np.float64))
            target = idle_posture(
                self.arms[rid],
                T_world_object=self.T_world_object,
                grasp=g,
                T_object_tool=None if g is None else self.T_object_tool[g],
                standoff_m=self.standoff_m,
                q_ref=self._last[rid],
                home_q=self._home[rid],
                active=(seg, np.asarray(self.arms[active].capsule_radii)),
                scene=self.scene,
                backoff_factors=self.planning.idle_backoff_factors,
                wanted_clearance_m=self.planning.idle_wanted_clearance,
            )
            self._idle_targets[rid] = target.q

    def _follow_idle_path(self, robot_id: str, waypoints: Array) -> None:
        """Follow ``waypoints`` (m, 6) [rad] (the worker's idle path) from the next tick, within v_max·T_c.

        The plan starts at the joints measured for the selection, the arm's last command is further on: a
        straight (guard-checked) segment joins them (:func:`~robots.planning.path_timing.commands_joining_plan`).
        A plan that starts too far from the arm stops it until the next plan (the straight line toward the
        idle posture is what the planner found blocked)."""
        q = self._last[robot_id]
        if waypoints.ndim != 2 or waypoints.shape[1] != 6 or waypoints.shape[0] < 2:
            return
        a_max = getattr(self.arms[robot_id], "a_max", None)
        limited = a_max is not None and bool(np.isfinite(a_max).any())
        plan = self._idle_paths.get(robot_id)
        if limited and plan is not None and plan[1] < plan[0].shape[0] and self._velocity[robot_id].any():
            return  # on its way along a plan, from rest to rest: a new plan is taken once the arm has stopped
        commands = commands_joining_plan(
            q,
            waypoints,
            self.arms[robot_id].v_max,
            self.comm_period_s,
            v_last=self._velocity[robot_id] if limited else None,
            a_max=a_max if limited else None,
        )
        if commands is None:
            gap = np.abs(waypoints[0] - q)
            logger.info(
                "%s: planned idle path starts %.3f rad (J%d) from the arm's last command; the arm waits for "
                "the next plan",
                robot_id,
                float(np.max(gap)),
                int(np.argmax(gap)) + 1,
            )
            wait_ticks = math.ceil(self.cell.method.timing.selection_period_s / self.comm_period_s) + 1
            self._idle_paths[robot_id] = (np.repeat(q[None], wait_ticks, axis=0), 0)
            return
        self._idle_paths[robot_id] = (commands, 0)

    def _idle_command(self, robot_id: str, goal: Array) -> tuple[Array, bool]:
        """The idle arm's next command [rad]: along its planned path while it has one, else one step of the
        straight line toward ``goal``; and whether it is a path command. Under acceleration limits the arm
        chases that command (:func:`~robots.planning.joint_acceleration.accel_limited_step`), arriving at
        rest at the path's end or the goal."""
        arm = self.arms[robot_id]
        q_last = self._last[robot_id]
        v_last = self._velocity[robot_id]
        plan = self._idle_paths.get(robot_id)
        if plan is not None:
            commands, i = plan
            if i < commands.shape[0]:  # timed within the speed and acceleration limits already
                return np.asarray(commands[i], dtype=np.float64), True
            del self._idle_paths[robot_id]
        if np.array_equal(q_last, goal) and not v_last.any():  # arrived, at rest
            return np.array(goal, dtype=np.float64), False
        return self._free_step(robot_id, joint_step(q_last, goal, arm.v_max, self.comm_period_s), goal), False

    def _free_step(self, robot_id: str, q_reference: Array, q_goal: Array) -> Array:
        """(6,) ``q_reference`` (a speed-limited command) under the arm's acceleration limits, stopping at
        ``q_goal`` [rad]; ``q_reference`` itself without them."""
        arm = self.arms[robot_id]
        a_max = getattr(arm, "a_max", None)
        if a_max is None or not np.isfinite(a_max).any():
            return q_reference
        return accel_limited_step(
            self._last[robot_id],
            self._velocity[robot_id],
            q_reference,
            q_goal,
            arm.v_max,
            a_max,
            self.comm_period_s,
        )

    # ------------------------------------------------------------------------------------------------------

    def _check_inputs(
        self, measured_q: Mapping[str, npt.ArrayLike], T_world_target: npt.ArrayLike
    ) -> tuple[dict[str, Array], Array]:
        meas: dict[str, Array] = {}
        for rid, q in measured_q.items():
            if rid not in self.arms:
                raise ControllerError(f"unknown robot {rid!r}")
            qa = np.asarray(q, dtype=np.float64)
            if qa.shape != (6,) or not np.all(np.isfinite(qa)):
                raise ControllerError(f"{rid}: measured q must be 6 finite joints [rad], got {qa}")
            meas[rid] = qa
        T = np.asarray(T_world_target, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ControllerError(f"T_world_target must be a finite (4, 4) pose, got shape {T.shape}")
        try:  # the IK's own check: a target it passes must not raise inside the tick (a half-done tick)
            rigid_poses(T, "T_world_target")
        except InvalidInputError as e:
            raise ControllerError(str(e)) from e
        return meas, T

    def brake(self, gripper_states: Mapping[str, GripperState]) -> ControllerOutput:
        """One period of every arm's stop at its acceleration limits, and nothing else (a latched hold: no
        transfer or idle move progresses). Each arm takes the next step of the stop the guard checked when
        its last command was accepted; two arms holding the object in a running transfer brake together (one
        β per period, the other holder on the first's object pose by IK,
        :func:`~robots.planning.coupled_motion.brake_together`). At rest the commands stay where they are."""
        ho = self._handover
        together: list[str] = []
        if ho is not None:
            ho.stop_slide()
            holding = ho.holders(gripper_states)
            together = [r for r in (ho.from_id, ho.to_id) if r in holding]
        commands: dict[str, Array] = {}
        if ho is not None and len(together) > 1:
            # both grippers on the cube (no slide): the first's stop moves the object, the other follows it
            members = [
                CoupledArm(r, ho.tool_object(r, 0.0), self._last[r], v_last=self._velocity[r]) for r in together
            ]
            braked, T_obj = brake_together(members, self.arms, self.comm_period_s, frozenset(together))
            commands.update(braked)
            self.T_world_object = np.asarray(T_obj, dtype=np.float64)
        for rid in self.robot_ids:
            if rid not in commands:
                commands[rid] = braking_step(
                    self._last[rid], self._velocity[rid], self._a_max(rid), self.comm_period_s
                )
        self._velocity = {rid: (q - self._last[rid]) / self.comm_period_s for rid, q in commands.items()}
        self._last = {rid: q.copy() for rid, q in commands.items()}
        if ho is None:
            self.T_world_object = self._object_pose()
        elif len(together) == 1:  # one gripper on the cube: the object moves with its stop
            r = together[0]
            self.T_world_object = self._object_pose_at(r, self._last[r], ho.tool_object(r, 0.0)).copy()
        holders = frozenset({self.active_id}) if ho is None else ho.holders(gripper_states)
        return ControllerOutput(
            commands={rid: q.copy() for rid, q in self._last.items()},
            gripper=dict(self._gripper_closed),
            T_world_object=self.T_world_object.copy(),
            held=True,
            hold_reason=self._operator_hold or "braking",
            transfer=ho.state() if ho is not None else TransferState(HandoverPhase.NONE),
            holders=holders,
            active_id=self.active_id,
        )

    def _a_max(self, robot_id: str) -> Array:
        a = getattr(self.arms[robot_id], "a_max", None)
        return np.full(6, np.inf) if a is None else np.asarray(a, dtype=np.float64)

    def tick(
        self,
        time_s: float,
        measured_q: Mapping[str, npt.ArrayLike],
        gripper_states: Mapping[str, GripperState],
        T_world_target: npt.ArrayLike,
    ) -> ControllerOutput:
        """One period T_c (see module).

        ``gripper_states``: each robot's reported :class:`~robots.kinematics.gripper_state.GripperState`
        (its values as plain strings work too). Bad input raises :class:`ControllerError` and changes nothing.
        """
        meas, T_target = self._check_inputs(measured_q, T_world_target)
        if not self._seeded:
            # start from where the arms are; the holder's measured q defines where the object is
            for rid, q in meas.items():
                self._last[rid] = q.copy()
                self._velocity[rid] = np.zeros(6)
            self._seeded = True
            self.T_world_object = self._object_pose()
        hold_reason = self._operator_hold or self._selection_hold
        refusals: dict[str, str] = {}
        transfer = TransferState()
        commands = {rid: q.copy() for rid, q in self._last.items()}

        ho = self._handover
        if ho is not None:
            step = ho.step(
                time_s=time_s,
                gripper_states=gripper_states,
                T_world_object=self.T_world_object,
                T_world_target=T_target,
                last_commands=self._last,
                last_velocities=self._velocity,
                arms=self.arms,
                guard=self.guard,
                comm_period_s=self.comm_period_s,
                target_hold_reason=hold_reason,
            )
            commands.update(step.commands)
            self._gripper_closed.update(step.gripper_closed)
            self.T_world_object = step.T_world_object
            hold_reason = step.hold_reason
            holders = step.holders
            transfer = step.state
            if step.finished:
                if step.active_id == ho.to_id:
                    self.grasp[ho.to_id] = ho.grasp
                    self.grasp[ho.from_id] = None
                    self.active_id = ho.to_id
                self._handover = None
        else:
            holders = frozenset({self.active_id})
            rid = self.active_id
            if hold_reason is None:
                sol = self._target_ik(rid, T_target)
                if not bool(sol.reachable[0]):
                    hold_reason = f"target unreachable for {rid}"
                else:
                    # the object moves along the SE(3) path to the target, as far as the arm follows this tick
                    # (IK per tick, within the speed limits, guard-checked): never a joint-space swing to a
                    # distant IK branch that would carry the object away from the target
                    T_tool_object = self._T_tool_object(rid)
                    res = coupled_step(
                        [
                            CoupledArm(
                                rid,
                                T_tool_object,
                                self._last[rid],
                                T_world_object_now=self._object_pose_at(rid, self._last[rid], T_tool_object),
                                q_target=np.array(sol.q[0], dtype=np.float64),
                                v_last=self._velocity[rid],
                            )
                        ],
                        self.T_world_object,
                        T_target,
                        arms=self.arms,
                        guard=self.guard,
                        comm_period_s=self.comm_period_s,
                        q_others={k: q for k, q in self._last.items() if k != rid},
                        holder_ids=holders,
                        transfer_ids=frozenset(),
                    )
                    commands[rid] = res.commands[rid]
                    if res.reason is not None:
                        hold_reason = res.reason
                        refusals[rid] = res.reason
        # idle arms
        busy = {self.active_id}
        if ho is not None:
            busy |= {ho.from_id, ho.to_id}
        for rid in self.robot_ids:
            if rid in busy:
                self._idle_paths.pop(rid, None)
                continue
            goal = self._idle_targets.get(rid)
            if goal is None:
                continue
            q_next, on_path = self._idle_command(rid, goal)
            v = self.guard.check(
                rid,
                self._last[rid],
                q_next,
                q_others={k: q for k, q in commands.items() if k != rid},
                T_world_object=self.T_world_object,
                holder_ids=holders,
                v_last=self._velocity[rid],
                report_distance=False,
            )
            commands[rid] = v.q_command
            if not v.accepted:
                refusals[rid] = v.reason or ""
            elif on_path:
                cmds, i = self._idle_paths[rid]
                self._idle_paths[rid] = (cmds, i + 1)
        for rid, q in commands.items():
            # an arm no step moved this tick (held, its handover ended or aborted) brakes instead of stopping
            # dead: along the stop the guard checked when its last command was accepted
            if self._velocity[rid].any() and np.array_equal(q, self._last[rid]):
                a_max = getattr(self.arms[rid], "a_max", None)
                if a_max is not None:
                    commands[rid] = braking_step(self._last[rid], self._velocity[rid], a_max, self.comm_period_s)
        self._velocity = {
            rid: (np.asarray(q, dtype=np.float64) - self._last[rid]) / self.comm_period_s
            for rid, q in commands.items()
        }
        self._last = {rid: np.asarray(q, dtype=np.float64).copy() for rid, q in commands.items()}
        if ho is None or self._handover is None:
            self.T_world_object = self._object_pose()
        held = hold_reason is not None
        return ControllerOutput(
            commands={rid: q.copy() for rid, q in self._last.items()},
            gripper=dict(self._gripper_closed),
            T_world_object=self.T_world_object.copy(),
            held=held,
            hold_reason=hold_reason,
            transfer=transfer if self._handover is not None else TransferState(HandoverPhase.NONE),
            holders=holders,
            active_id=self.active_id,
            refusals=refusals,
        )


__all__ = ["CellController", "ControllerError", "ControllerOutput"]
