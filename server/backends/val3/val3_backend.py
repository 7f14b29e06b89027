"""The real-controller backend: an RX60 on a CS8 running ros-industrial/staubli_val3_driver.

Two TCP links (``shared/reference/controller-protocol.md``): the motion port (JOINT_TRAJ_PT service requests,
one outstanding at a time, as the ROS client does) and the state port (JOINT_POSITION at 50 Hz, STATUS at
10 Hz). All asyncio, no threads.

Streaming. :meth:`Val3Backend.send_joint_command` only stores the LATEST guarded target and wakes a sender
task, so the service's loop never waits on the network. The sender sends it when (a) the previous request was
answered and (b) the controller's estimated queue of motion ends within one comm period (the driver runs every
point to completion, so feeding it faster than it moves only fills its 10-slot buffer and adds latency;
superseded targets are dropped instead). Each point's velocity fraction is the smallest that finishes the move
from the last sent point within T_c (:mod:`server.backends.val3.velocity_fraction`).

Faults. A FAILURE reply, a reply timeout, a bad or unexpected frame, the link closing, no JOINT_POSITION for
``feedback_timeout_s``: the arm is faulted with a reason, a STOP (seq −4) is sent if the motion link is still
sound, both sockets are closed and reconnected with doubling back-off. STATUS with e-stop, drives off, an
error or motion not possible faults the arm while it lasts (links stay up). After every (re)connection the
first request is a STOP (whatever an earlier session left buffered is dropped), commands are refused until
fresh feedback arrived, and no target from before the fault is ever sent.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import GripperConfig, Val3BackendConfig
from server.backends.arm_backend import ArmBackend, BackendError, BackendStatus, JointFeedback
from server.backends.timed_gripper import TimedGripper
from server.backends.val3.rx60_controller import RX60_NOMINAL_SPEED_RAD_S
from server.backends.val3.simple_message import (
    CommType,
    ConnectionClosedError,
    JointPosition,
    JointTrajPt,
    ReplyCode,
    SimpleMessageError,
    SpecialSeq,
    Status,
    TriState,
    encode,
    joints_from_q,
    read_message,
)
from server.backends.val3.velocity_fraction import velocity_fraction

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]


class Val3BackendError(BackendError):
    """Base of the val3 backend's errors."""


class JointCommandOutOfLimitsError(Val3BackendError):
    """A commanded joint outside the arm's position limits: refused, nothing sent."""

    def __init__(self, joint: int, value: float, lower: float, upper: float) -> None:
        self.joint = joint
        self.value = value
        self.lower = lower
        self.upper = upper
        super().__init__(f"joint {joint + 1} command {value:.4f} rad outside [{lower:.4f}, {upper:.4f}] rad")


class BackendNotReadyError(Val3BackendError):
    """A command while the link is down, faulted, or without fresh feedback: refused, nothing sent."""

    def __init__(self, robot_id: str, reason: str | None) -> None:
        self.robot_id = robot_id
        self.reason = reason
        super().__init__(f"{robot_id}: not accepting commands ({reason})")


class _SessionFaultError(Exception):
    def __init__(self, reason: str, *, motion_link_sound: bool = True) -> None:
        self.reason = reason
        self.motion_link_sound = motion_link_sound
        super().__init__(reason)


@dataclass(frozen=True)
class _Command:
    q: Array
    """Guarded joint target (6,) [rad]."""
    time_s: float
    """Monotonic time it was given [s]."""


@dataclass(frozen=True)
class FaultRecord:
    """One fault, for the operator's log."""

    time_s: float
    """Monotonic time [s]."""
    reason: str


class Val3Backend(ArmBackend):
    """One RX60 behind staubli_val3_driver (see the module docstring for the streaming and fault rules)."""

    supervises_feedback = True  # the watchdog: feedback_timeout_s, stall-aware

    def __init__(
        self,
        robot_id: str,
        config: Val3BackendConfig,
        *,
        q_lower: npt.ArrayLike,
        q_upper: npt.ArrayLike,
        v_max: npt.ArrayLike,
        gripper: GripperConfig,
        comm_period_s: float,
        v_nominal: npt.ArrayLike = RX60_NOMINAL_SPEED_RAD_S,
        min_velocity_fraction: float = 0.01,
    ) -> None:
        self.robot_id = robot_id
        self.config = config
        self.q_lower = np.asarray(q_lower, dtype=np.float64).reshape(6)  # [rad]
        self.q_upper = np.asarray(q_upper, dtype=np.float64).reshape(6)  # [rad]
        self.v_max = np.asarray(v_max, dtype=np.float64).reshape(6)  # [rad/s]
        self.v_nominal = np.asarray(v_nominal, dtype=np.float64).reshape(6)  # [rad/s], velocity = 1.0
        self.comm_period_s = comm_period_s  # T_c [s]
        self.gripper = TimedGripper(close_time_s=gripper.close_time_s, open_time_s=gripper.open_time_s)
        # f_max = min_i v_max_i / v_nom_i: joint i never exceeds f·v_nom_i ≤ v_max_i.
        self._f_max = float(min(1.0, np.min(self.v_max / self.v_nominal)))
        self._f_min = min(min_velocity_fraction, self._f_max)
        self.stale_after_s = 1.5 * comm_period_s
        """A target older than this is never sent (the service streams a new one every T_c) [s]."""

        self.fault_log: collections.deque[FaultRecord] = collections.deque(maxlen=100)
        """Recent faults, oldest first."""
        self.reply_rtts_s: collections.deque[float] = collections.deque(maxlen=10000)
        """Round trip of each answered motion request (request written → reply decoded) [s]."""
        self.points_sent = 0

        self._supervisor: asyncio.Task[None] | None = None
        self._first_outcome = asyncio.Event()
        self._wake = asyncio.Event()
        self._stop_done = asyncio.Event()
        self._stopping = False
        self._connected = False
        self._ready = False
        self._ready_once = False
        """The current session got ready (resets the back-off when it ends)."""
        self._stop_acked = False
        self._outstanding = False
        """A motion request is written and its reply not yet read."""
        self._link_reason: str | None = "not started"
        self._controller_fault: str | None = None
        self._feedback: JointFeedback | None = None
        self._session_feedback_s: float | None = None
        self._session_started_s = 0.0
        self._in_motion: bool | None = None
        self._pending: _Command | None = None
        self._stop_requested = False
        self._last_sent_q: Array | None = None
        self._busy_until_s = 0.0
        self._seq = 0

    # ------------------------------------------------------------------------------------------------------
    # ArmBackend

    async def start(self) -> None:
        if self._supervisor is not None:
            return
        self._stopping = False
        self._first_outcome.clear()
        self._supervisor = asyncio.create_task(self._supervise(), name=f"val3-{self.robot_id}")
        await self._first_outcome.wait()

    async def stop(self) -> None:
        await self.hold()
        self._stopping = True
        if self._supervisor is not None:
            self._supervisor.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._supervisor
            self._supervisor = None
        self._connected = self._ready = False
        self._link_reason = "stopped"

    async def send_joint_command(self, q_rad: npt.NDArray[np.float64]) -> None:
        q = np.asarray(q_rad, dtype=np.float64)
        if q.shape != (6,):
            raise ValueError(f"joint command must have shape (6,), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"joint command is not finite: {q}")
        bad = np.flatnonzero((q < self.q_lower) | (q > self.q_upper))
        if bad.size:  # defence in depth: the guard already checked
            j = int(bad[0])
            raise JointCommandOutOfLimitsError(j, float(q[j]), float(self.q_lower[j]), float(self.q_upper[j]))
        if not self._ready or self._controller_fault is not None:
            raise BackendNotReadyError(self.robot_id, self.status().reason)
        self._pending = _Command(q=q.copy(), time_s=time.monotonic())
        self._wake.set()

    async def hold(self) -> None:
        """Drop any unsent target and send STOP (seq −4); returns once it is answered or the link gave up."""
        self._pending = None
        if not self._connected:
            return
        self._stop_done.clear()
        self._stop_requested = True
        self._wake.set()
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(2.0 * self.config.reply_timeout_s):
                await self._stop_done.wait()

    def feedback(self) -> JointFeedback | None:
        """The latest measured joints (kept across a reconnection; its ``time_s`` tells its age)."""
        return self._feedback

    def status(self) -> BackendStatus:
        if self._ready:
            faulted = self._controller_fault is not None
            reason = self._controller_fault
        else:
            faulted = True
            reason = self._link_reason if self._link_reason else "waiting for feedback"
        return BackendStatus(
            connected=self._connected,
            faulted=faulted,
            reason=reason,
            last_feedback_time_s=None if self._feedback is None else self._feedback.time_s,
            in_motion=self._in_motion,
        )

    # ------------------------------------------------------------------------------------------------------
    # connection management

    def _fault(self, reason: str) -> None:
        logger.warning("%s: faulted: %s", self.robot_id, reason)
        self.fault_log.append(FaultRecord(time.monotonic(), reason))

    async def _supervise(self) -> None:
        first, largest = self.config.reconnect_backoff_s
        backoff = first
        cfg = self.config
        while not self._stopping:
            writers: list[asyncio.StreamWriter] = []
            try:
                try:
                    async with asyncio.timeout(cfg.connect_timeout_s):
                        m_r, m_w = await asyncio.open_connection(cfg.host, cfg.motion_port)
                    writers.append(m_w)
                    async with asyncio.timeout(cfg.connect_timeout_s):
                        s_r, s_w = await asyncio.open_connection(cfg.host, cfg.state_port)
                    writers.append(s_w)
                except (OSError, TimeoutError) as e:
                    reason = f"cannot connect to {cfg.host} ports {cfg.motion_port}/{cfg.state_port}: {e!r}"
                    if self._link_reason != reason:
                        self._fault(reason)
                    self._link_reason = reason
                else:
                    reason = await self._run_session(m_r, m_w, s_r)
                    if self._ready_once:
                        backoff = first
                    self._fault(reason)
                    self._link_reason = reason
            finally:
                self._connected = self._ready = False
                self._pending = None
                self._stop_done.set()
                for w in writers:
                    w.close()
            self._first_outcome.set()
            await asyncio.sleep(backoff)
            backoff = min(2.0 * backoff, largest)

    async def _run_session(
        self, m_r: asyncio.StreamReader, m_w: asyncio.StreamWriter, s_r: asyncio.StreamReader
    ) -> str:
        """Run one connection until it faults; returns the reason."""
        self._connected = True
        self._ready = self._stop_acked = self._ready_once = False
        self._link_reason = "waiting for feedback"
        self._controller_fault = None
        self._in_motion = None
        self._pending = None
        self._stop_requested = False
        self._last_sent_q = None
        self._busy_until_s = 0.0
        self._session_feedback_s = None
        self._session_started_s = time.monotonic()
        self._outstanding = False
        tasks = [
            asyncio.create_task(self._sender(m_r, m_w)),
            asyncio.create_task(self._state_reader(s_r)),
            asyncio.create_task(self._watchdog()),
        ]
        sound = True
        try:
            done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_EXCEPTION)
            exc = next(iter(done)).exception()
            if isinstance(exc, _SessionFaultError):
                reason, sound = exc.reason, exc.motion_link_sound
            else:
                reason, sound = f"internal error: {exc!r}", False
                logger.error("%s: session ended", self.robot_id, exc_info=exc)
            self._link_reason = reason  # what status() reports from now on (not "waiting for feedback")
        finally:
            # Not ready from this instant: the sender sends nothing more and the service sees the fault at its
            # next tick, however long the tasks take to unwind. (They unwind at once: every timeout here is an
            # ``asyncio.timeout`` block, because Python 3.11's ``asyncio.wait_for`` swallows a cancellation that
            # arrives as its awaitable completes, which left a sender streaming points after its state reader
            # had died.)
            if self._link_reason is None:
                self._link_reason = "session ended"
            self._ready = False
            self._pending = None
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
        if sound and not self._outstanding:  # hold the arm before letting go of the link
            with contextlib.suppress(_SessionFaultError, OSError):
                await self._request(m_r, m_w, self._stop_point())
        return reason

    def _maybe_ready(self) -> None:
        if not self._ready and self._stop_acked and self._session_feedback_s is not None:
            self._ready = self._ready_once = True
            self._link_reason = None
            logger.info("%s: link ready", self.robot_id)
            self._first_outcome.set()

    # ------------------------------------------------------------------------------------------------------
    # motion link

    def _stop_point(self) -> JointTrajPt:
        return JointTrajPt(seq=SpecialSeq.STOP_TRAJECTORY, comm_type=CommType.SERVICE_REQUEST)

    async def _request(self, m_r: asyncio.StreamReader, m_w: asyncio.StreamWriter, msg: JointTrajPt) -> None:
        """Send one service request and check its reply (one outstanding at a time)."""
        timeout = self.config.reply_timeout_s
        self._outstanding = True
        t0 = time.perf_counter()
        try:
            m_w.write(encode(msg))
            async with asyncio.timeout(timeout):
                await m_w.drain()
                reply = await read_message(m_r)
        except TimeoutError:
            raise _SessionFaultError(
                f"no reply to JOINT_TRAJ_PT seq {msg.seq} within {timeout:.3f} s", motion_link_sound=False
            ) from None
        except ConnectionClosedError:
            raise _SessionFaultError(
                "link lost: motion port closed by controller", motion_link_sound=False
            ) from None
        except SimpleMessageError as e:
            raise _SessionFaultError(f"bad frame on motion port: {e}", motion_link_sound=False) from None
        except OSError as e:
            raise _SessionFaultError(f"link lost on motion port: {e!r}", motion_link_sound=False) from None
        self._outstanding = False
        self.reply_rtts_s.append(time.perf_counter() - t0)
        if not (
            isinstance(reply, JointTrajPt) and reply.comm_type == CommType.SERVICE_REPLY and reply.seq == msg.seq
        ):
            raise _SessionFaultError(
                f"unexpected reply on motion port to seq {msg.seq}: {reply!r}", motion_link_sound=False
            )
        if reply.reply_code != ReplyCode.SUCCESS:
            raise _SessionFaultError(
                f"controller answered {reply.reply_code.name} to JOINT_TRAJ_PT seq {msg.seq}"
                + (" (STOP)" if msg.seq == SpecialSeq.STOP_TRAJECTORY else " (out of range or buffer full)")
            )

    async def _sender(self, m_r: asyncio.StreamReader, m_w: asyncio.StreamWriter) -> None:
        await self._request(m_r, m_w, self._stop_point())  # fresh state: drop what a past session left
        self._stop_acked = True
        self._maybe_ready()
        while True:
            if self._stop_requested:
                self._stop_requested = False
                await self._request(m_r, m_w, self._stop_point())
                self._last_sent_q = None
                self._busy_until_s = time.monotonic()
                self._stop_done.set()
                continue
            cmd = self._pending
            if cmd is None or not self._ready or self._controller_fault is not None:
                self._pending = None
                self._wake.clear()
                await self._wake.wait()
                continue
            now = time.monotonic()
            if now - cmd.time_s > self.stale_after_s:
                self._pending = None
                continue
            # Pace on the controller's estimated queue: send when it ends within one comm period.
            wait_s = self._busy_until_s - self.comm_period_s - now
            if wait_s > 0.0:
                self._wake.clear()
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(wait_s):
                        await self._wake.wait()
                continue
            self._pending = None
            await self._send_point(m_r, m_w, cmd)

    async def _send_point(self, m_r: asyncio.StreamReader, m_w: asyncio.StreamWriter, cmd: _Command) -> None:
        if self._last_sent_q is not None:
            q_from = self._last_sent_q
        else:
            assert self._feedback is not None  # ready implies feedback
            q_from = self._feedback.q
        speed = velocity_fraction(
            q_from,
            cmd.q,
            v_nominal_rad_s=self.v_nominal,
            period_s=self.comm_period_s,
            f_min=self._f_min,
            f_max=self._f_max,
        )
        seq = self._seq
        self._seq = (self._seq + 1) % 2**31
        msg = JointTrajPt(
            seq=seq,
            joints=joints_from_q(cmd.q),
            velocity=speed.velocity,
            duration=speed.duration_s,
            comm_type=CommType.SERVICE_REQUEST,
        )
        await self._request(m_r, m_w, msg)
        self.points_sent += 1
        now = time.monotonic()
        self._last_sent_q = cmd.q
        self._busy_until_s = max(now, self._busy_until_s) + speed.duration_s

    # ------------------------------------------------------------------------------------------------------
    # state link

    async def _state_reader(self, s_r: asyncio.StreamReader) -> None:
        while True:
            try:
                msg = await read_message(s_r)
            except ConnectionClosedError:
                raise _SessionFaultError("link lost: state port closed by controller") from None
            except SimpleMessageError as e:
                raise _SessionFaultError(f"bad frame on state port: {e}") from None
            except OSError as e:
                raise _SessionFaultError(f"link lost on state port: {e!r}") from None
            if msg.comm_type != CommType.TOPIC:
                raise _SessionFaultError(f"unexpected {msg.comm_type.name} on state port")
            if isinstance(msg, JointPosition):
                now = time.monotonic()
                self._feedback = JointFeedback(q=np.array(msg.joints[:6], dtype=np.float64), time_s=now)
                self._session_feedback_s = now
                self._maybe_ready()
            elif isinstance(msg, Status):
                self._on_status(msg)
            else:
                raise _SessionFaultError(f"unexpected {type(msg).__name__} on state port")

    def _on_status(self, msg: Status) -> None:
        self._in_motion = None if msg.in_motion == TriState.UNKNOWN else msg.in_motion == TriState.TRUE
        reasons = []
        if msg.e_stopped == TriState.TRUE:
            reasons.append("e-stop pressed")
        if msg.drives_powered == TriState.FALSE:
            reasons.append("drives off")
        if msg.in_error == TriState.TRUE:
            reasons.append(f"controller in error (code {msg.error_code})")
        if msg.motion_possible == TriState.FALSE:
            reasons.append("motion not possible")
        fault = "controller: " + ", ".join(reasons) if reasons else None
        if fault != self._controller_fault:
            if fault is not None:
                self._fault(fault)
                self._pending = None
                self._stop_requested = True  # clear the driver's buffer, so nothing resumes by itself
                self._wake.set()
            else:
                logger.info("%s: controller fault cleared", self.robot_id)
            self._controller_fault = fault

    async def _watchdog(self) -> None:
        """Fault after ``feedback_timeout_s`` without JOINT_POSITION, counted while this loop could listen.

        If this process itself stalled (the watchdog woke late by more than half the timeout), silence during
        the stall says nothing about the controller: it gets a fresh window from the moment we are back.
        """
        timeout = self.config.feedback_timeout_s
        tick = min(timeout / 4.0, 0.025)  # [s]
        listening_since = self._session_started_s
        while True:
            asleep_at = time.monotonic()
            await asyncio.sleep(tick)
            now = time.monotonic()
            if now - asleep_at - tick > 0.5 * timeout:
                logger.debug("%s: event loop stalled %.3f s", self.robot_id, now - asleep_at - tick)
                listening_since = now
                continue
            last = self._session_feedback_s
            silent = now - max(listening_since, self._session_started_s if last is None else last)
            if silent > timeout:
                raise _SessionFaultError(f"no feedback for {silent:.3f} s (limit {timeout:.3f} s)")
