"""Following-error watchdog: per joint, the measured position against the commanded path (ros2_control's path
tolerance, as its joint_trajectory_controller checks it), so an arm that is blocked, or slowed by a pendant
speed override below 100 %, faults within a bounded time instead of going unnoticed.

The commands an arm was sent over the last ``lag_s`` (and the last one before them, where it should have
arrived) span, per joint, the interval the measured position may lie in: a joint commanded at speed v may
trail its latest command by v·lag_s, no more. So the tolerance on the distance to the latest command is

    tol_j = |v_j| · lag_s + ε,    lag_s = LAG_PERIODS · T_c + feedback latency + host allowance,

(v_j the commanded speed over the window, ε = :data:`TOLERANCE_RAD`), written as the envelope of the window's
commands: the error of joint j is how far q_meas,j lies outside [min, max] of those commands. The arm faults
("following error") when some joint's error stays above ε for :data:`TRIP_PERIODS` consecutive fresh feedback
frames. A blocked arm commanded at speed v trips after at most lag_s + ε/v + TRIP_PERIODS·T_c.

Not tripped by host stalls: every check uses the feedback's own receipt time and only the commands sent
before it, a check after a gap longer than :data:`STALL_S` (the service's process did not run) starts the count
again, and the history is reset whenever the arm is not commanded (held: STOP leaves the arm short of its last
point; faulted; resynchronised). Pure logic with injected times (:meth:`check`), no clock of its own.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

LAG_PERIODS = 4
"""Command periods an arm may trail its commands: the val3 driver's point in progress and the next one, one
period for the feedback frame to be taken, one for it to be read [T_c]."""
FEEDBACK_LATENCY_S = 0.02
"""The feedback stream's period (the driver's 50 Hz JOINT_POSITION): a frame is up to this old [s]."""
HOST_ALLOWANCE_S = 0.1
"""A controller process descheduled this long by a loaded host still counts as following [s]."""
TOLERANCE_RAD = 0.02
"""ε: a joint may lie this far outside its commanded envelope [rad] (1.1°)."""
TRIP_PERIODS = 3
"""Consecutive fresh feedback frames over the tolerance before the arm faults."""
STALL_S = 0.054
"""A check this long after the previous one follows a stall of this process: the count starts again [s]."""


@dataclass(frozen=True)
class FollowingError:
    """The worst joint of one check."""

    joint: int
    """0-based joint index."""
    error_rad: float
    """Distance outside the commanded envelope [rad]."""


class FollowingErrorWatchdog:
    """One per service; arms by id. See the module docstring."""

    def __init__(self, robot_ids: list[str], *, comm_period_s: float) -> None:
        self.lag_s = LAG_PERIODS * comm_period_s + FEEDBACK_LATENCY_S + HOST_ALLOWANCE_S
        """How long the arm may trail its commands [s]."""
        self.comm_period_s = comm_period_s
        self._commands: dict[str, deque[tuple[float, Array]]] = {r: deque() for r in robot_ids}
        self._last_feedback_s: dict[str, float] = {r: -np.inf for r in robot_ids}
        self._last_check_s: dict[str, float | None] = {r: None for r in robot_ids}
        self._over: dict[str, int] = dict.fromkeys(robot_ids, 0)
        self._faults: dict[str, str] = {}

    # ------------------------------------------------------------------ inputs

    def command_sent(self, robot_id: str, time_s: float, q_command: Array, q_measured: Array) -> None:
        """A joint command (6,) [rad] went to the arm at ``time_s`` [s]. After a reset the measured joints are
        the first point of the envelope (the arm starts from where it is)."""
        history = self._commands[robot_id]
        if not history:
            history.append((time_s, np.array(q_measured, dtype=np.float64)))
        history.append((time_s, np.array(q_command, dtype=np.float64)))

    def reset(self, robot_id: str) -> None:
        """The arm is not following commands now (held, faulted, resynchronised): forget its history."""
        self._commands[robot_id].clear()
        self._over[robot_id] = 0
        self._last_check_s[robot_id] = None

    def reset_all(self) -> None:
        for robot_id in self._commands:
            self.reset(robot_id)

    # ------------------------------------------------------------------ the check

    def check(self, robot_id: str, feedback_time_s: float, q_measured: Array, *, now_s: float) -> str | None:
        """Check one feedback frame (received at ``feedback_time_s``); return the fault reason when the arm has
        just exceeded its tolerance (it is then latched: :meth:`fault`), else None."""
        if robot_id in self._faults:
            return None
        if feedback_time_s <= self._last_feedback_s[robot_id]:
            return None  # no fresh frame
        self._last_feedback_s[robot_id] = feedback_time_s
        previous = self._last_check_s[robot_id]
        self._last_check_s[robot_id] = now_s
        if previous is not None and now_s - previous > STALL_S:
            self._over[robot_id] = 0  # this process stalled: what it sees now is not a trend
        worst = self.error(robot_id, feedback_time_s, q_measured)
        if worst is None or worst.error_rad <= TOLERANCE_RAD:
            self._over[robot_id] = 0
            return None
        self._over[robot_id] += 1
        if self._over[robot_id] < TRIP_PERIODS:
            return None
        reason = (
            f"following error: joint {worst.joint + 1} is {worst.error_rad:.3f} rad off its commanded path "
            f"(tolerance {TOLERANCE_RAD} rad beyond {1000 * self.lag_s:.0f} ms of commands, "
            f"{TRIP_PERIODS} frames in a row): blocked, or slowed by a speed override"
        )
        self._faults[robot_id] = reason
        return reason

    def error(self, robot_id: str, feedback_time_s: float, q_measured: Array) -> FollowingError | None:
        """The worst joint's distance outside the envelope of the commands of [t − lag_s, t]; None without
        commands."""
        history = self._commands[robot_id]
        start = feedback_time_s - self.lag_s
        # keep one command at or before the window's start: where the arm should have arrived by then
        while len(history) > 1 and history[1][0] <= start:
            history.popleft()
        window = [q for t, q in history if t <= feedback_time_s]
        if not window:
            return None
        Q = np.asarray(window)
        q = np.asarray(q_measured, dtype=np.float64)
        outside = np.maximum(np.maximum(Q.min(axis=0) - q, q - Q.max(axis=0)), 0.0)
        j = int(np.argmax(outside))
        return FollowingError(j, float(outside[j]))

    # ------------------------------------------------------------------ latched faults

    def fault(self, robot_id: str) -> str | None:
        """The latched following-error reason of the arm, or None."""
        return self._faults.get(robot_id)

    def clear_faults(self) -> list[str]:
        """The operator resumes: forget the latched faults (a still blocked arm trips again); their arms."""
        cleared = list(self._faults)
        self._faults.clear()
        for robot_id in cleared:
            self.reset(robot_id)
        return cleared


__all__ = ["FollowingError", "FollowingErrorWatchdog"]
