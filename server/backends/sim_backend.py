"""The simulated RX60: tracks the latest joint command under the joint speed and acceleration limits.

An asyncio task wakes every feedback period T_c (absolute deadlines, no drift) and moves each measured
joint toward the command along the straight joint-space line, no joint faster than ``v_max`` (optionally
through a first-order lag) and no joint's speed changing by more than ``a_max·dt`` in a step (the real arm's
drives cannot either: a command stream that stops dead makes the simulated arm overshoot and come back, a
hold brakes at ``a_max``), then publishes the measured joints. The gripper is a
:class:`~server.backends.timed_gripper.TimedGripper`.

Fault switches for tests: :meth:`SimBackend.fail_link` (link lost: disconnected and faulted),
:meth:`SimBackend.freeze` (the link stays up but no feedback arrives), :meth:`SimBackend.raise_error`
(a controller error: faulted, the arm stops), and :meth:`SimBackend.clear_faults`.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from config.schema import GripperConfig, SimBackendConfig
from robots.planning.joint_acceleration import accel_limited_step, braking_path
from server.backends.arm_backend import ArmBackend, BackendStatus, JointFeedback
from server.backends.timed_gripper import TimedGripper

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]


class JointCommandError(ValueError):
    """A joint command the backend refuses (wrong shape, not finite, outside the position limits)."""


class SimBackend(ArmBackend):
    """A simulated arm; see the module docstring."""

    brakes_with_the_controller = True

    def __init__(
        self,
        robot_id: str,
        config: SimBackendConfig,
        *,
        q_initial: npt.ArrayLike,
        q_lower: npt.ArrayLike,
        q_upper: npt.ArrayLike,
        v_max: npt.ArrayLike,
        gripper: GripperConfig,
        comm_period_s: float,
        gripper_closed: bool = False,
        clock: Callable[[], float] = time.monotonic,
        a_max: npt.ArrayLike | None = None,
    ) -> None:
        self.robot_id = robot_id
        self.clock = clock
        """Monotonic clock [s] of the arm's loop and of its gripper's stroke."""
        self.config = config
        self.q_lower: Array = np.asarray(q_lower, dtype=np.float64).copy()
        self.q_upper: Array = np.asarray(q_upper, dtype=np.float64).copy()
        self.v_max: Array = np.asarray(v_max, dtype=np.float64).copy()
        self.a_max: Array = np.full(6, np.inf) if a_max is None else np.asarray(a_max, dtype=np.float64).copy()
        """(6,) joint acceleration limits [rad/s²] (inf: none)."""
        q0 = np.asarray(q_initial, dtype=np.float64)
        self._check(q0, what="q_initial")
        self.comm_period_s = comm_period_s
        self.feedback_period_s = config.feedback_period_s
        self.gripper = TimedGripper(
            close_time_s=gripper.close_time_s, open_time_s=gripper.open_time_s, closed=gripper_closed, clock=clock
        )
        self._q: Array = q0.copy()
        """Simulated joint positions (6,) [rad]."""
        self._v: Array = np.zeros(6)
        """Simulated joint velocities (6,) [rad/s]."""
        self._q_command: Array = q0.copy()
        self._stream_rest: Array = q0.copy()
        """Where the command stream comes to rest if it brakes from its last command at a_max [rad]."""
        self._steps_since_command = 0
        """Servo steps since the last new command: the stream moves while this is at most 1 (the command is
        about a period ahead; a step that runs before the next command arrives, as the real-time loops drift,
        must not brake); after that the stream has stopped and the arm slows to stop on the command it has."""
        self._feedback: JointFeedback | None = None
        self._connected = True
        self._fault_reason: str | None = None
        self._frozen = False
        self._blocked = False
        self._task: asyncio.Task[None] | None = None
        self._last_step_s: float | None = None
        self.commands_received = 0
        """Number of joint commands accepted (tests and benchmarks)."""
        self.last_command_time_s: float | None = None
        """Monotonic time of the last accepted command [s]."""

    # ------------------------------------------------------------------ ArmBackend

    async def start(self) -> None:
        if self._task is not None:
            return
        self._last_step_s = self.clock()
        self._publish(self._last_step_s)
        self._task = asyncio.create_task(self._run(), name=f"sim-backend-{self.robot_id}")

    async def stop(self) -> None:
        await self.hold()
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None

    async def send_joint_command(self, q_rad: npt.ArrayLike) -> None:
        q = np.asarray(q_rad, dtype=np.float64)
        self._check(q, what="joint command")
        if not self._connected or self._fault_reason is not None:
            # a lost link delivers nothing; a faulted controller refuses motion
            return
        if not np.array_equal(q, self._q_command):
            self._steps_since_command = 0
        # where the stream would come to rest if it braked from this command (its speed: the step over T_c)
        v_stream = np.clip((q - self._q_command) / self.comm_period_s, -self.v_max, self.v_max)
        stop = braking_path(q, v_stream, self.a_max, self.comm_period_s) if np.isfinite(self.a_max).any() else None
        self._stream_rest = np.asarray(
            q if stop is None or stop.shape[0] == 0 else stop[-1], dtype=np.float64
        ).copy()
        self._q_command = q.copy()
        self.commands_received += 1
        self.last_command_time_s = self.clock()

    async def hold(self) -> None:
        self._hold_here()

    def _hold_here(self) -> None:
        """Stop where the arm can: at rest here, moving at the end of its synchronised stop at a_max (as a
        controller's STOP brakes; it does not stop dead)."""
        path = braking_path(self._q, self._v, self.a_max, self.comm_period_s)
        end = self._q if path.shape[0] == 0 else path[-1]
        self._q_command = np.clip(end, self.q_lower, self.q_upper)
        self._stream_rest = self._q_command.copy()
        self._steps_since_command = 2

    def feedback(self) -> JointFeedback | None:
        return self._feedback

    def status(self) -> BackendStatus:
        return BackendStatus(
            connected=self._connected,
            faulted=self._fault_reason is not None,
            reason=self._fault_reason,
            last_feedback_time_s=None if self._feedback is None else self._feedback.time_s,
            in_motion=bool(np.any(np.abs(self._q_command - self._q) > 1e-9)),
        )

    # ------------------------------------------------------------------ fault switches (tests)

    def fail_link(self, reason: str = "link lost") -> None:
        """The link drops: disconnected and faulted; the arm stops where it is."""
        self._connected = False
        self._fault_reason = reason
        self._hold_here()
        logger.warning("%s: simulated link failure: %s", self.robot_id, reason)

    def freeze(self) -> None:
        """Feedback stops arriving (the link looks up); the arm keeps its last command."""
        self._frozen = True
        logger.warning("%s: simulated feedback freeze", self.robot_id)

    def raise_error(self, reason: str) -> None:
        """The controller reports an error: faulted, the arm stops."""
        self._fault_reason = reason
        self._hold_here()
        logger.warning("%s: simulated controller error: %s", self.robot_id, reason)

    def block(self) -> None:
        """The arm is blocked (an obstruction): commands are accepted, feedback flows, the joints do not move."""
        self._blocked = True
        logger.warning("%s: simulated blocked arm", self.robot_id)

    def clear_faults(self) -> None:
        """Back to normal: connected, not faulted, feedback flowing; the arm holds where it is."""
        self._connected = True
        self._fault_reason = None
        self._frozen = False
        self._blocked = False
        self._hold_here()

    @property
    def q_command(self) -> Array:
        """The command being tracked (6,) [rad]."""
        return self._q_command.copy()

    # ------------------------------------------------------------------ simulation

    def _check(self, q: Array, *, what: str) -> None:
        if q.shape != (6,):
            raise JointCommandError(f"{self.robot_id}: {what} must have shape (6,), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise JointCommandError(f"{self.robot_id}: {what} is not finite: {q}")
        bad = np.flatnonzero((q < self.q_lower - 1e-9) | (q > self.q_upper + 1e-9))
        if bad.size:
            j = int(bad[0])
            raise JointCommandError(
                f"{self.robot_id}: {what} J{j + 1} = {q[j]:.4f} rad outside "
                f"[{self.q_lower[j]:.4f}, {self.q_upper[j]:.4f}]"
            )

    def step(self, dt_s: float) -> None:
        """Advance the servo by ``dt_s`` [s] toward the command along the straight line in joint space, as a
        controller's joint interpolation does: the joint that needs longest at its v_max sets the pace, every
        joint arrives together. (Clipping each joint separately would bend the path off the segment the
        command guard checked.)"""
        if self._blocked:
            self._v = np.zeros(6)
            return
        if not dt_s > 0.0:
            return
        error = self._q_command - self._q
        lag = self.config.tracking_lag_s
        if lag > 0.0:
            error = error * (1.0 - math.exp(-dt_s / lag))
        max_step = self.v_max * dt_s
        scale = min(1.0, float(np.min(max_step / np.maximum(np.abs(error), 1e-12))))
        if not np.isfinite(self.a_max).any():
            self._v = scale * error / dt_s
            self._q = np.clip(self._q + scale * error, self.q_lower, self.q_upper)
            return
        # the drives: each joint's speed changes by at most a_max·dt; toward a command at rest it slows in time
        # to stop on it (the stopping rule of robots.planning.joint_acceleration)
        q_ref = self._q + scale * error
        # the stopping rule aims where the stream would stop: a steady stream is followed at its own speed, an arm
        # that fell behind catches up without overshooting the stream, and a stream that stopped is landed on
        goal = self._stream_rest if self._steps_since_command <= 1 else self._q_command
        q_next = accel_limited_step(self._q, self._v, q_ref, goal, self.v_max, self.a_max, dt_s)
        q_next = np.clip(q_next, self.q_lower, self.q_upper)
        self._v = (q_next - self._q) / dt_s
        self._q = q_next
        self._steps_since_command += 1

    def simulate_period(self, dt_s: float) -> None:
        """One feedback period on simulated time, as the arm's own loop does it: move for ``dt_s`` [s], then
        publish the joints stamped with the clock's reading (a lost link neither moves nor publishes, a
        frozen one moves silently). For a session that runs without the event loop's task (not started)."""
        if self._connected:
            self.step(dt_s)
            if not self._frozen:
                self._publish(self.clock())

    def _publish(self, now_s: float) -> None:
        self._feedback = JointFeedback(q=self._q.copy(), time_s=now_s)

    async def _run(self) -> None:
        period = self.feedback_period_s
        next_s = self.clock() + period
        while True:
            await asyncio.sleep(max(0.0, next_s - self.clock()))
            now = self.clock()
            assert self._last_step_s is not None
            if self._connected:
                self.step(now - self._last_step_s)
            self._last_step_s = now
            if self._connected and not self._frozen:
                self._publish(now)
            next_s += period
            if next_s < now:  # fell behind (a stalled loop): skip the missed reports, keep the phase
                next_s += math.ceil((now - next_s) / period) * period
