"""The operator's target: where the operator wants the object (the cube) to be, in the world frame.

Two ways to move it (docs/teleop-protocol.md):

- absolute pose commands: a stream of poses (a device sampled at its own rate). An accepted pose is the
  target's *goal*; every T_c :meth:`OperatorTarget.step` moves the target toward it along the straight line
  (position linear, orientation the short-arc slerp) no faster than ``server.max_linear_speed`` [m/s] and
  ``max_angular_speed`` [rad/s]: a pose farther than one step saturates, it is not refused. A pose is refused
  as a ``jump`` when it is farther than ``server.max_step_m`` [m] or rotated more than ``max_step_rad`` [rad]
  from the client's own previous pose (a discontinuity of its stream) and from the current target; the first
  pose of a stream (after a resume or a twist) is measured from the target. A pose no available arm reaches
  with a free grasp (the reachability check the service supplies: IK of each arm with each grasp) is refused
  as ``unreachable``: the target goes on to the stream's last reachable pose and stops there; the refused pose
  still counts as the stream's previous pose, so the stream goes on as soon as its poses come back within
  reach;
- twist commands (linear [m/s], angular [rad/s], world frame, about the object's origin), integrated every
  T_c by :meth:`OperatorTarget.step`, refused above ``server.max_linear_speed`` / ``max_angular_speed``, and
  expiring ``timing.twist_timeout_s`` after the last one (deadman). A twist step that would leave the
  reachable workspace is not taken (the target stops at the edge).

Either way the target never runs more than ``server.max_lead_m`` / ``max_lead_rad`` ahead of the object
(the pose the service passes to :meth:`OperatorTarget.step`): a step that would take it farther waits for the
arms (:attr:`OperatorTarget.waiting_for_object`), so a target the arms cannot follow is never far from them.

``hold`` freezes the target and refuses motion commands until ``resume``, which restarts from the object's
actual pose so that resuming never jumps.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from config.schema import ServerConfig, TimingConfig
from robots.geometry.se3 import (
    pose_matrix,
    pose_to_position_quat,
    quat_angle_between,
    quat_conjugate,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_normalize,
)
from server.runtime.hold_latch import HoldLatch
from server.teleop.messages import ErrorCode, ProtocolError

logger = logging.getLogger(__name__)

MAX_STEP_PERIODS = 2.0
"""A twist step integrates at most this many comm periods T_c [1] (see :meth:`OperatorTarget.step`)."""

Array = npt.NDArray[np.float64]

ReachCheck = Callable[[Array], bool]
"""``reachable(T_world_object (4, 4)) -> bool``: some available arm reaches it with a free grasp."""


class OperatorTarget:
    """The target object pose and the operator's motion commands; see the module docstring."""

    def __init__(
        self,
        server: ServerConfig,
        timing: TimingConfig,
        *,
        T_world_target: npt.ArrayLike,
        reachable: ReachCheck,
        hold_latch: HoldLatch | None = None,
    ) -> None:
        self._server = server
        self._timing = timing
        self._reachable = reachable
        p, q = pose_to_position_quat(np.asarray(T_world_target, dtype=np.float64))
        self._position: Array = p
        """Target object position (3,) [m], world."""
        self._orientation: Array = q
        """Target object orientation (4,) wxyz, world."""
        self._linear: Array = np.zeros(3)
        """Active twist: linear velocity (3,) [m/s]."""
        self._angular: Array = np.zeros(3)
        """Active twist: angular velocity (3,) [rad/s]."""
        self._twist_time_s: float | None = None
        self._last_step_s: float | None = None
        self._latch = hold_latch if hold_latch is not None else HoldLatch()
        """Held or not (the service's own latch when it passes one: one latch for both)."""
        self.at_workspace_edge = False
        """The last twist step was not taken because the pose would be unreachable."""
        self.speed_scale = 1.0
        """Fraction of the operator's speed the target moves at, in (0, 1] (1: not slowed): the selection's
        ``operator_speed_scale``, below 1 while the Virtual Robot slows the operator down so that a handover
        fits (issue 11, item 5). Scales twists and the approach of a pose goal alike."""
        self.waiting_for_object = False
        """The last step was not taken because the target would have run more than the lead bound ahead of
        the object."""
        self._goal: tuple[Array, Array] | None = None
        """The pose (position (3,) [m], wxyz (4,)) the target moves toward (the last accepted pose command)."""
        self._stream_pose: tuple[Array, Array] | None = None
        """The client's previous pose command, accepted or unreachable (None: no pose stream going on)."""
        self._T_world_object: Array | None = None
        """The object's pose (4, 4) at the last :meth:`step` (None: no lead bound, the caller gave none)."""
        self.version = 0
        """Increments on every accepted change of the target (a refused command leaves it alone)."""
        self._unsent_since_s: float | None = None

    # ------------------------------------------------------------------ state

    @property
    def T_world_target(self) -> Array:
        """(4, 4) target object pose in the world."""
        return pose_matrix(self._position, self._orientation)

    @property
    def position(self) -> Array:
        return self._position.copy()

    @property
    def orientation_wxyz(self) -> Array:
        return self._orientation.copy()

    @property
    def held(self) -> bool:
        return self._latch.held

    @property
    def hold_reason(self) -> str | None:
        return self._latch.reason

    @property
    def twist_active(self) -> bool:
        return self._twist_time_s is not None

    @property
    def goal_active(self) -> bool:
        """A pose command's goal is still ahead of the target."""
        return self._goal is not None

    # ------------------------------------------------------------------ commands

    def set_pose(self, position: npt.ArrayLike, orientation_wxyz: npt.ArrayLike, *, now_s: float) -> None:
        """Make a pose the target's goal, or raise :class:`ProtocolError` (held, jump, unreachable); see the
        module. The target moves toward the goal in :meth:`step`, at the speed caps."""
        self._refuse_if_held()
        p = np.asarray(position, dtype=np.float64)
        q = quat_normalize(orientation_wxyz)
        srv = self._server
        step_m, step_rad = self._distance(p, q, self._position, self._orientation)
        if self._stream_pose is not None and (step_m > srv.max_step_m or step_rad > srv.max_step_rad):
            # a continuous stream whose target lags (saturated, waiting for the arms, stopped out of reach) is
            # measured from its own previous pose, never from the stale target
            step_m, step_rad = self._distance(p, q, *self._stream_pose)
            what = "your previous pose"
        else:
            what = "the current target"
        if step_m > srv.max_step_m or step_rad > srv.max_step_rad:
            raise ProtocolError(
                ErrorCode.JUMP,
                f"pose is {step_m * 1000:.0f} mm / {np.degrees(step_rad):.0f} deg from {what}; "
                f"the largest step is {srv.max_step_m * 1000:.0f} mm / {np.degrees(srv.max_step_rad):.0f} deg",
            )
        self._stream_pose = (p, q)
        if not self._reachable(pose_matrix(p, q)):
            # the goal stays the stream's last reachable pose: the target stops there; the next pose within
            # reach goes on from it
            raise ProtocolError(ErrorCode.UNREACHABLE, "no available arm reaches that pose with a free grasp")
        self._goal = (p, q)
        self._linear[:] = 0.0
        self._angular[:] = 0.0
        self._twist_time_s = None
        self.at_workspace_edge = False
        self._changed(now_s)

    def set_twist(self, linear: npt.ArrayLike, angular: npt.ArrayLike, *, now_s: float) -> None:
        """Accept a twist (world frame) or raise :class:`ProtocolError` (held, too fast)."""
        self._refuse_if_held()
        v = np.asarray(linear, dtype=np.float64)
        w = np.asarray(angular, dtype=np.float64)
        v_norm, w_norm = float(np.linalg.norm(v)), float(np.linalg.norm(w))
        if v_norm > self._server.max_linear_speed or w_norm > self._server.max_angular_speed:
            raise ProtocolError(
                ErrorCode.TOO_FAST,
                f"twist {v_norm:.3f} m/s, {w_norm:.3f} rad/s exceeds the limits "
                f"{self._server.max_linear_speed} m/s, {self._server.max_angular_speed} rad/s",
            )
        self.step(now_s)  # integrate the previous twist up to now before switching
        self._goal = None  # a twist takes over from a pose stream
        self._stream_pose = None
        self._linear, self._angular = v.copy(), w.copy()
        self._twist_time_s = now_s
        self._changed(now_s)

    def hold(self, reason: str) -> None:
        """Freeze the target; motion commands are refused until :meth:`resume`."""
        self._linear[:] = 0.0
        self._angular[:] = 0.0
        self._twist_time_s = None
        self._goal = None
        self._stream_pose = None
        if self._latch.latch(reason):
            logger.info("operator target held: %s", reason)

    def resume(self, T_world_object: npt.ArrayLike, *, now_s: float) -> None:
        """Release the hold; the target restarts from the object's actual pose (4, 4)."""
        T = np.asarray(T_world_object, dtype=np.float64)
        self._position, self._orientation = pose_to_position_quat(T)
        self._goal = None
        self._stream_pose = None
        self._latch.release()
        self._last_step_s = now_s
        self._changed(now_s)

    # ------------------------------------------------------------------ integration

    def step(self, now_s: float, *, T_world_object: npt.ArrayLike | None = None) -> None:
        """Move the target up to ``now_s`` [s] (every T_c): integrate the active twist (expiring it after the
        deadman time) or move toward the pose goal at the speed caps, both times :attr:`speed_scale` (the
        twist's deadman still runs on the real clock); ``T_world_object`` (4, 4): where the object is, for the
        lead bound (None: the last one given, if any)."""
        scale = min(1.0, max(0.0, float(self.speed_scale)))
        if T_world_object is not None:
            self._T_world_object = np.asarray(T_world_object, dtype=np.float64)
        last = self._last_step_s
        self._last_step_s = now_s
        if last is None or self.held:
            return
        if self._goal is not None:
            # at most MAX_STEP_PERIODS of motion per step, as for a twist (after a stall of this process)
            dt = min(now_s - last, MAX_STEP_PERIODS * self._timing.comm_period_s) * scale
            if dt > 0.0:
                self._step_toward_goal(dt)
            return
        if self._twist_time_s is None:
            return
        end_s = min(now_s, self._twist_time_s + self._timing.twist_timeout_s)
        # at most MAX_STEP_PERIODS of motion per step: after a stall of this process (the arms were not
        # commanded either) the target resumes from where it was instead of jumping ahead of the object
        dt = min(end_s - max(last, self._twist_time_s), MAX_STEP_PERIODS * self._timing.comm_period_s) * scale
        # a zero twist tries no move (no reach check, and the edge flag keeps telling about the last move tried)
        moving = bool(np.any(self._linear != 0.0) or np.any(self._angular != 0.0))
        if dt > 0.0 and moving:
            p = self._position + self._linear * dt
            # world-frame angular velocity: q(t + dt) = exp(ω dt) ⊗ q(t)
            q = quat_normalize(quat_multiply(quat_exp(self._angular * dt), self._orientation))
            self._try_move(p, q)
        if now_s >= self._twist_time_s + self._timing.twist_timeout_s:
            logger.debug("twist expired (deadman %.3f s)", self._timing.twist_timeout_s)
            self._linear[:] = 0.0
            self._angular[:] = 0.0
            self._twist_time_s = None

    def _step_toward_goal(self, dt_s: float) -> None:
        """One step of ``dt_s`` [s] along the straight line to the goal, the same fraction of the way in
        position and in orientation, neither faster than its cap; the goal is dropped once reached."""
        assert self._goal is not None
        p_goal, q_goal = self._goal
        srv = self._server
        # world-frame rotation from the target to the goal, short arc: q_goal = exp(r) ⊗ q
        q_rel = quat_multiply(q_goal, quat_conjugate(self._orientation))
        if q_rel[0] < 0.0:
            q_rel = -q_rel
        rotvec = quat_log(q_rel)
        d = p_goal - self._position
        dist_m, angle_rad = float(np.linalg.norm(d)), float(np.linalg.norm(rotvec))
        fraction = min(
            1.0,
            srv.max_linear_speed * dt_s / max(dist_m, 1e-12),
            srv.max_angular_speed * dt_s / max(angle_rad, 1e-12),
        )
        if fraction >= 1.0:
            p, q = p_goal.copy(), q_goal.copy()
        else:
            p = self._position + fraction * d
            q = quat_normalize(quat_multiply(quat_exp(fraction * rotvec), self._orientation))
        if self._try_move(p, q) and fraction >= 1.0:
            self._goal = None

    def _try_move(self, p: Array, q: Array) -> bool:
        """Move the target to (p (3,) [m], q wxyz) unless that runs beyond the lead bound (and farther than it
        is now: a target already beyond it, after a resume or a hold of the arms, may come back) or out of
        reach; True when moved."""
        T_object = self._T_world_object
        if T_object is not None:
            p_obj, q_obj = pose_to_position_quat(T_object)
            lead_m, lead_rad = self._distance(p, q, p_obj, q_obj)
            now_m, now_rad = self._distance(self._position, self._orientation, p_obj, q_obj)
            srv = self._server
            too_far_m = lead_m > srv.max_lead_m and lead_m > now_m
            if too_far_m or (lead_rad > srv.max_lead_rad and lead_rad > now_rad):
                self.waiting_for_object = True
                return False
        self.waiting_for_object = False
        if not self._reachable(pose_matrix(p, q)):
            self.at_workspace_edge = True
            return False
        self._position, self._orientation = p, q
        self.at_workspace_edge = False
        return True

    # ------------------------------------------------------------------ helpers

    @staticmethod
    def _distance(p_a: Array, q_a: Array, p_b: Array, q_b: Array) -> tuple[float, float]:
        """(distance [m], rotation angle [rad]) between two poses given as position (3,) and wxyz (4,)."""
        return float(np.linalg.norm(p_a - p_b)), float(quat_angle_between(q_a, q_b))

    def _refuse_if_held(self) -> None:
        if self._latch.held:
            raise ProtocolError(ErrorCode.HELD, f"held ({self._latch.reason}); send resume first")

    def take_unsent_since(self) -> float | None:
        """Arrival time [s] of the oldest accepted command since the previous call (None: nothing new).

        The command loop calls it once per tick, right after :meth:`step`: every command counted here is in
        that tick's target, so its latency is measured from the OLDEST of them, not only the latest."""
        since, self._unsent_since_s = self._unsent_since_s, None
        return since

    def _changed(self, now_s: float) -> None:
        self.version += 1
        if self._unsent_since_s is None:
            self._unsent_since_s = now_s
