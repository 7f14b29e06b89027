"""The operator's target: where the operator wants the object (the cube) to be, in the world frame.

Two ways to move it (docs/teleop-protocol.md):

- absolute pose commands, refused as a jump when farther than ``server.max_step_m`` [m] or rotated more
  than ``server.max_step_rad`` [rad] from the current target, and refused when no available arm reaches the
  pose with any free grasp (the reachability check the service supplies: IK of each arm with each grasp);
- twist commands (linear [m/s], angular [rad/s], world frame, about the object's origin), integrated every
  T_c by :meth:`OperatorTarget.step`, refused above ``server.max_linear_speed`` / ``max_angular_speed``, and
  expiring ``timing.twist_timeout_s`` after the last one (deadman). A twist step that would leave the
  reachable workspace is not taken (the target stops at the edge).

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
    quat_exp,
    quat_multiply,
    quat_normalize,
)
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
        self._hold_reason: str | None = None
        self.at_workspace_edge = False
        """The last twist step was not taken because the pose would be unreachable."""
        self.version = 0
        """Increments on every accepted change of the target (a refused command leaves it alone)."""
        self._unsent_since_s: float | None = None
        self.speed_scale = 1.0
        """Fraction of the operator's speed the target moves at (the selection's ``operator_speed_scale``:
        below 1 while the Virtual Robot slows the operator down so that a handover fits)."""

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
        return self._hold_reason is not None

    @property
    def hold_reason(self) -> str | None:
        return self._hold_reason

    @property
    def twist_active(self) -> bool:
        return self._twist_time_s is not None

    # ------------------------------------------------------------------ commands

    def set_pose(self, position: npt.ArrayLike, orientation_wxyz: npt.ArrayLike, *, now_s: float) -> None:
        """Accept an absolute target or raise :class:`ProtocolError` (held, jump, unreachable)."""
        self._refuse_if_held()
        p = np.asarray(position, dtype=np.float64)
        q = quat_normalize(orientation_wxyz)
        step_m = float(np.linalg.norm(p - self._position))
        step_rad = float(quat_angle_between(q, self._orientation))
        if step_m > self._server.max_step_m or step_rad > self._server.max_step_rad:
            raise ProtocolError(
                ErrorCode.JUMP,
                f"pose is {step_m * 1000:.0f} mm / {np.degrees(step_rad):.0f} deg from the current target; "
                f"the largest step is {self._server.max_step_m * 1000:.0f} mm / "
                f"{np.degrees(self._server.max_step_rad):.0f} deg",
            )
        if not self._reachable(pose_matrix(p, q)):
            raise ProtocolError(ErrorCode.UNREACHABLE, "no available arm reaches that pose with a free grasp")
        self._position, self._orientation = p, q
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
        self._linear, self._angular = v.copy(), w.copy()
        self._twist_time_s = now_s
        self._changed(now_s)

    def hold(self, reason: str) -> None:
        """Freeze the target; motion commands are refused until :meth:`resume`."""
        self._linear[:] = 0.0
        self._angular[:] = 0.0
        self._twist_time_s = None
        if self._hold_reason is None:
            logger.info("operator target held: %s", reason)
        self._hold_reason = reason

    def resume(self, T_world_object: npt.ArrayLike, *, now_s: float) -> None:
        """Release the hold; the target restarts from the object's actual pose (4, 4)."""
        T = np.asarray(T_world_object, dtype=np.float64)
        self._position, self._orientation = pose_to_position_quat(T)
        self._hold_reason = None
        self._last_step_s = now_s
        self._changed(now_s)

    # ------------------------------------------------------------------ integration

    def step(self, now_s: float) -> None:
        """Integrate the active twist up to ``now_s`` [s] (every T_c); expire it after the deadman time."""
        last = self._last_step_s
        self._last_step_s = now_s
        if self._twist_time_s is None or last is None or self.held:
            return
        end_s = min(now_s, self._twist_time_s + self._timing.twist_timeout_s)
        # at most MAX_STEP_PERIODS of motion per step: after a stall of this process (the arms were not
        # commanded either) the target resumes from where it was instead of jumping ahead of the object
        dt = min(end_s - max(last, self._twist_time_s), MAX_STEP_PERIODS * self._timing.comm_period_s)
        # a zero twist tries no move (no reach check, and the edge flag keeps telling about the last move tried)
        moving = bool(np.any(self._linear != 0.0) or np.any(self._angular != 0.0))
        if dt > 0.0 and moving:
            dt_scaled = dt * self.speed_scale  # the twist as the Virtual Robot lets it move [s]
            p = self._position + self._linear * dt_scaled
            # world-frame angular velocity: q(t + dt) = exp(ω dt) ⊗ q(t)
            q = quat_normalize(quat_multiply(quat_exp(self._angular * dt_scaled), self._orientation))
            if self._reachable(pose_matrix(p, q)):
                self._position, self._orientation = p, q
                self.at_workspace_edge = False
            else:
                self.at_workspace_edge = True
        if now_s >= self._twist_time_s + self._timing.twist_timeout_s:
            logger.debug("twist expired (deadman %.3f s)", self._timing.twist_timeout_s)
            self._linear[:] = 0.0
            self._angular[:] = 0.0
            self._twist_time_s = None

    # ------------------------------------------------------------------ helpers

    def _refuse_if_held(self) -> None:
        if self._hold_reason is not None:
            raise ProtocolError(ErrorCode.HELD, f"held ({self._hold_reason}); send resume first")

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
