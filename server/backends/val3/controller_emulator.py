"""An emulated CS8 controller running staubli_val3_driver: the controller side of simple_message over TCP.

Faithful to the driver's described behaviour (``shared/reference/controller-protocol.md``):

- motion port (default 11000): one client; every JOINT_TRAJ_PT SERVICE_REQUEST gets a JOINT_TRAJ_PT
  SERVICE_REPLY echoing ``seq`` (rest zero), SUCCESS as soon as the point is buffered, FAILURE when the frame
  can't be decoded, a joint is outside the RX60 manual ranges, ``velocity`` ≤ 0 (or > 1), or the 10-slot point
  buffer is full. ``seq`` −4 (STOP) empties the buffer and stops the arm where it is; −1, −2, −3 are
  acknowledged and change nothing. A frame whose length prefix is out of range closes the link (no frame
  boundary is left to resynchronise on).
- state port (default 11002): JOINT_POSITION (TOPIC) every 20 ms, STATUS every 5th cycle.

Motion model (documented, not measured on a CS8): each point is a VAL3 ``movej`` without blending, executed in
order. A move from q₀ to q₁ at fraction ``v`` takes ``T = maxᵢ |q₁ᵢ − q₀ᵢ| / (v · s · v_nomᵢ)`` where
``v_nom`` are the RX60 nominal joint speeds and ``s`` the monitor speed override (the pendant's %, 1.0 by
default); every joint is interpolated linearly over the same ``T`` (all arrive together, like ``movej`` under
a joint speed limit), with no acceleration ramps. The buffer counts every point not yet reached (the one
executing included). Closing the motion link does NOT stop the arm: buffered points still run (do not rely on
a disconnect to stop a real driver either). E-stop and drives off empty the buffer and stop the arm at once;
while drives are off every point is answered FAILURE (STOP is always SUCCESS).

Fault switches for tests and demos: :meth:`drop_link`, :meth:`stop_feedback`, :meth:`e_stop`,
:meth:`fail_requests`, :meth:`send_garbage`, :meth:`clear_faults`.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from server.backends.val3.rx60_controller import (
    RX60_MANUAL_LOWER_RAD,
    RX60_MANUAL_UPPER_RAD,
    RX60_NOMINAL_SPEED_RAD_S,
)
from server.backends.val3.simple_message import (
    BadLengthError,
    CommType,
    ConnectionClosedError,
    JointPosition,
    JointTrajPt,
    ReplyCode,
    RobotMode,
    ShortReadError,
    SimpleMessageError,
    SpecialSeq,
    Status,
    TriState,
    encode,
    joints_from_q,
    read_message,
)

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ReceivedPoint:
    """One JOINT_TRAJ_PT request as the emulator received it, and what it answered."""

    time_s: float
    """Monotonic receive time [s]."""
    seq: int
    q: Array
    """First 6 joints (6,) [rad]."""
    velocity: float
    """Requested fraction of the nominal speeds."""
    reply: ReplyCode
    buffer_occupancy: int
    """Points in the buffer right after this request was handled."""


@dataclass
class _Move:
    q_start: Array
    q_goal: Array
    duration_s: float
    elapsed_s: float = 0.0


class ControllerEmulator:
    """A CS8 running staubli_val3_driver, on two TCP server sockets (port 0: an ephemeral port)."""

    def __init__(
        self,
        motion_port: int = 11000,
        state_port: int = 11002,
        host: str = "127.0.0.1",
        *,
        q_initial: npt.ArrayLike | None = None,
        q_lower: npt.ArrayLike = RX60_MANUAL_LOWER_RAD,
        q_upper: npt.ArrayLike = RX60_MANUAL_UPPER_RAD,
        v_nominal: npt.ArrayLike = RX60_NOMINAL_SPEED_RAD_S,
        buffer_size: int = 10,
        feedback_period_s: float = 0.020,
        status_every: int = 5,
        speed_override: float = 1.0,
    ) -> None:
        self.host = host
        self._requested_ports = (motion_port, state_port)
        self.motion_port = motion_port
        """The bound motion port (the real one after :meth:`start` when 0 was asked)."""
        self.state_port = state_port
        self._q = np.zeros(6) if q_initial is None else np.array(q_initial, dtype=np.float64).reshape(6)
        self.q_lower = np.asarray(q_lower, dtype=np.float64).reshape(6)
        self.q_upper = np.asarray(q_upper, dtype=np.float64).reshape(6)
        self.v_nominal = np.asarray(v_nominal, dtype=np.float64).reshape(6)  # [rad/s]
        if buffer_size < 1:
            raise ValueError("buffer_size must be ≥ 1")
        self.buffer_size = buffer_size
        self.feedback_period_s = feedback_period_s  # [s]
        self.status_every = status_every
        self.speed_override = speed_override
        """Monitor speed override (fraction of the requested speed), like the pendant's speed %."""

        self.received: list[ReceivedPoint] = []
        """Every JOINT_TRAJ_PT request, in arrival order (tests read it)."""
        self.max_buffer_occupancy = 0
        self.feedback_cycles = 0

        self._buffer: collections.deque[tuple[Array, float]] = collections.deque()
        self._move: _Move | None = None
        self._feeding = True
        self._e_stopped = False
        self._drives_powered = True
        self._failing = False
        self._blocked = False
        self._motion_server: asyncio.Server | None = None
        self._state_server: asyncio.Server | None = None
        self._motion_writer: asyncio.StreamWriter | None = None
        self._state_writers: set[asyncio.StreamWriter] = set()
        self._tick_task: asyncio.Task[None] | None = None
        self._seq = 0

    # ------------------------------------------------------------------------------------------------------
    # lifecycle

    async def start(self) -> None:
        """Bind both ports (again on the same ones after a :meth:`stop`) and start feeding back."""
        motion_port = self.motion_port if self.motion_port else self._requested_ports[0]
        state_port = self.state_port if self.state_port else self._requested_ports[1]
        self._motion_server = await asyncio.start_server(self._handle_motion, self.host, motion_port)
        self._state_server = await asyncio.start_server(self._handle_state, self.host, state_port)
        self.motion_port = self._motion_server.sockets[0].getsockname()[1]
        self.state_port = self._state_server.sockets[0].getsockname()[1]
        self._tick_task = asyncio.create_task(self._tick_loop(), name="emulator-tick")
        logger.info("controller emulator on %s motion %d state %d", self.host, self.motion_port, self.state_port)

    async def stop(self) -> None:
        """Power off: close every socket, end every task; motion stops."""
        for server in (self._motion_server, self._state_server):
            if server is not None:
                server.close()
        self.drop_link()
        if self._tick_task is not None:
            self._tick_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._tick_task
            self._tick_task = None
        for server in (self._motion_server, self._state_server):
            if server is not None:
                await server.wait_closed()
        self._motion_server = self._state_server = None
        self._reset_motion()

    # ------------------------------------------------------------------------------------------------------
    # what tests read

    @property
    def q(self) -> Array:
        """Current joint positions (6,) [rad]."""
        return self._q.copy()

    @property
    def buffer_occupancy(self) -> int:
        return len(self._buffer) + (1 if self._move is not None else 0)

    @property
    def in_motion(self) -> bool:
        return self.buffer_occupancy > 0

    @property
    def motion_connected(self) -> bool:
        return self._motion_writer is not None

    @property
    def state_clients(self) -> int:
        return len(self._state_writers)

    # ------------------------------------------------------------------------------------------------------
    # fault switches

    def drop_link(self) -> None:
        """Close the current client connections on both ports (clients may connect again)."""
        writers = list(self._state_writers)
        if self._motion_writer is not None:
            writers.append(self._motion_writer)
        for w in writers:
            w.close()
        self._state_writers.clear()
        self._motion_writer = None

    def stop_feedback(self) -> None:
        """Keep the links up but send nothing on the state port (a hung controller task)."""
        self._feeding = False

    def e_stop(self) -> None:
        """Emergency stop: drives off, buffer emptied, arm stopped; STATUS reports it."""
        self._e_stopped = True
        self._drives_powered = False
        self._reset_motion()

    def fail_requests(self, failing: bool = True) -> None:
        """Answer every motion point with FAILURE (STOP still succeeds)."""
        self._failing = failing

    def block(self, blocked: bool = True) -> None:
        """The arm is blocked (an obstruction): points are accepted and answered SUCCESS, the joints stay."""
        self._blocked = blocked

    def send_garbage(self, data: bytes, *, link: Literal["state", "motion"] = "state") -> None:
        """Write raw bytes to the connected client(s) of one link."""
        writers = list(self._state_writers) if link == "state" else [self._motion_writer]
        for w in writers:
            if w is not None:
                w.write(data)

    def clear_faults(self) -> None:
        """Release the e-stop, power the drives, feed back again, accept points again."""
        self._e_stopped = False
        self._drives_powered = True
        self._feeding = True
        self._failing = False
        self._blocked = False

    # ------------------------------------------------------------------------------------------------------
    # motion

    def _reset_motion(self) -> None:
        self._buffer.clear()
        self._move = None

    def _move_to(self, q_goal: Array, velocity: float) -> _Move:
        # T = max_i |Δq_i| / (v · s · v_nom_i): the slowest joint sets the time, all arrive together.
        dq = np.abs(q_goal - self._q)
        duration = float(np.max(dq / (velocity * self.speed_override * self.v_nominal)))
        return _Move(q_start=self._q.copy(), q_goal=q_goal, duration_s=duration)

    def _advance(self, dt_s: float) -> None:
        """Run the buffered moves for dt_s [s]."""
        if self._blocked:  # the moves are "done" without moving: the buffer never fills
            self._reset_motion()
            return
        while dt_s > 0.0 or (self._move is not None and self._move.elapsed_s >= self._move.duration_s):
            if self._move is None:
                if not self._buffer:
                    return
                q_goal, velocity = self._buffer.popleft()
                self._move = self._move_to(q_goal, velocity)
            move = self._move
            step = min(dt_s, move.duration_s - move.elapsed_s)
            move.elapsed_s += step
            dt_s -= step
            if move.elapsed_s >= move.duration_s:
                self._q = move.q_goal.copy()
                self._move = None
            else:
                s = move.elapsed_s / move.duration_s
                self._q = move.q_start + s * (move.q_goal - move.q_start)

    def _handle_point(self, msg: JointTrajPt) -> ReplyCode:
        if msg.seq == SpecialSeq.STOP_TRAJECTORY:
            self._reset_motion()
            return ReplyCode.SUCCESS
        if msg.seq < 0:
            return ReplyCode.SUCCESS if msg.seq >= SpecialSeq.STOP_TRAJECTORY else ReplyCode.FAILURE
        q = np.array(msg.joints[:6], dtype=np.float64)
        if self._failing or not self._drives_powered or self._e_stopped:
            return ReplyCode.FAILURE
        if np.any(q < self.q_lower) or np.any(q > self.q_upper):
            return ReplyCode.FAILURE
        if not (0.0 < msg.velocity <= 1.0):
            return ReplyCode.FAILURE
        if self.buffer_occupancy >= self.buffer_size:
            return ReplyCode.FAILURE
        self._buffer.append((q, float(msg.velocity)))
        self.max_buffer_occupancy = max(self.max_buffer_occupancy, self.buffer_occupancy)
        return ReplyCode.SUCCESS

    async def _handle_motion(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self._motion_writer is not None:  # the driver serves one motion client
            writer.close()
            return
        self._motion_writer = writer
        try:
            while True:
                try:
                    msg = await read_message(reader)
                except (ConnectionClosedError, ShortReadError, ConnectionError):
                    return
                except BadLengthError as e:
                    if e.expected is None:  # no frame boundary left
                        logger.warning("emulator: closing motion link: %s", e)
                        return
                    writer.write(encode(_reply(0, ReplyCode.FAILURE)))
                    continue
                except SimpleMessageError as e:  # whole frame read, body not decodable
                    logger.info("emulator: undecodable request: %s", e)
                    writer.write(encode(_reply(0, ReplyCode.FAILURE)))
                    continue
                if not (isinstance(msg, JointTrajPt) and msg.comm_type == CommType.SERVICE_REQUEST):
                    writer.write(encode(_reply(0, ReplyCode.FAILURE)))
                    continue
                code = self._handle_point(msg)
                self.received.append(
                    ReceivedPoint(
                        time_s=time.monotonic(),
                        seq=msg.seq,
                        q=np.array(msg.joints[:6], dtype=np.float64),
                        velocity=msg.velocity,
                        reply=code,
                        buffer_occupancy=self.buffer_occupancy,
                    )
                )
                writer.write(encode(_reply(msg.seq, code)))
                await writer.drain()
        finally:
            if self._motion_writer is writer:
                self._motion_writer = None
            writer.close()

    # ------------------------------------------------------------------------------------------------------
    # state

    async def _handle_state(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._state_writers.add(writer)
        try:
            while await reader.read(1024):  # the driver ignores anything sent to it here
                pass
        except ConnectionError:
            pass
        finally:
            self._state_writers.discard(writer)
            writer.close()

    def _status(self) -> Status:
        def tri(b: bool) -> TriState:
            return TriState.TRUE if b else TriState.FALSE

        return Status(
            drives_powered=tri(self._drives_powered),
            e_stopped=tri(self._e_stopped),
            error_code=0,
            in_error=tri(self._e_stopped),
            in_motion=tri(self.in_motion),
            mode=RobotMode.AUTO,
            motion_possible=tri(self._drives_powered and not self._e_stopped),
        )

    async def _tick_loop(self) -> None:
        loop = asyncio.get_running_loop()
        last = loop.time()
        next_tick = last + self.feedback_period_s
        while True:
            await asyncio.sleep(max(0.0, next_tick - loop.time()))
            now = loop.time()
            next_tick = max(next_tick + self.feedback_period_s, now)  # no burst after a stall
            self._advance(now - last)
            last = now
            self.feedback_cycles += 1
            if not self._feeding or not self._state_writers:
                continue
            self._seq += 1
            frames = encode(JointPosition(seq=self._seq, joints=joints_from_q(self._q)))
            if self.feedback_cycles % self.status_every == 0:
                frames += encode(self._status())
            for w in list(self._state_writers):
                if w.is_closing() or w.transport.get_write_buffer_size() > 65536:  # a client that stopped reading
                    self._state_writers.discard(w)
                    w.close()
                    continue
                w.write(frames)


def _reply(seq: int, code: ReplyCode) -> JointTrajPt:
    return JointTrajPt(seq=seq, comm_type=CommType.SERVICE_REPLY, reply_code=code)
