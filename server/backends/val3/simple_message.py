"""ROS-Industrial ``simple_message`` codec for staubli_val3_driver (little-endian, as on a CS8).

Wire format (``shared/reference/controller-protocol.md``, from industrial_core ``simple_message/*.h``)::

    PREFIX int32 length  (= bytes of HEADER + BODY)
    HEADER int32 msg_type, int32 comm_type, int32 reply_code
    BODY   per message type (below)

Only the three messages the driver speaks are decoded: JOINT_POSITION (10), JOINT_TRAJ_PT (11) and STATUS
(13). Anything else is an error, never a guess: a decoder that raised is poisoned and the connection must be
reset (after a bad frame the byte stream has no known frame boundary left).
"""

from __future__ import annotations

import asyncio
import enum
import math
import struct
from dataclasses import dataclass, field

N_JOINTS_WIRE = 10
"""simple_message carries 10 joint slots; an RX60 uses the first 6, the rest are 0."""

MAX_FRAME_LENGTH = 1024
"""Largest ``length`` prefix accepted [bytes]; the driver's longest message is far shorter."""

PREFIX = struct.Struct("<i")
HEADER = struct.Struct("<iii")
_JOINTS = f"{N_JOINTS_WIRE}f"
JOINT_POSITION_BODY = struct.Struct(f"<i{_JOINTS}")  # seq, joints[10]             44 bytes
JOINT_TRAJ_PT_BODY = struct.Struct(f"<i{_JOINTS}ff")  # seq, joints[10], vel, dur  52 bytes
STATUS_BODY = struct.Struct("<7i")  # drives_powered … motion_possible                 28 bytes


class MsgType(enum.IntEnum):
    PING = 1
    JOINT_POSITION = 10
    JOINT_TRAJ_PT = 11
    JOINT_TRAJ = 12
    STATUS = 13
    JOINT_TRAJ_PT_FULL = 14
    JOINT_FEEDBACK = 15


class CommType(enum.IntEnum):
    TOPIC = 1
    SERVICE_REQUEST = 2
    SERVICE_REPLY = 3


class ReplyCode(enum.IntEnum):
    INVALID = 0
    SUCCESS = 1
    FAILURE = 2


class SpecialSeq(enum.IntEnum):
    """JOINT_TRAJ_PT ``seq`` values with a meaning of their own."""

    START_TRAJECTORY_DOWNLOAD = -1
    START_TRAJECTORY_STREAMING = -2
    END_TRAJECTORY = -3
    STOP_TRAJECTORY = -4
    """Reset motion: the driver empties its point buffer and stops the arm."""


class TriState(enum.IntEnum):
    UNKNOWN = -1
    FALSE = 0
    TRUE = 1


class RobotMode(enum.IntEnum):
    UNKNOWN = -1
    MANUAL = 1
    AUTO = 2


# ----------------------------------------------------------------------------------------------------------
# Errors


class SimpleMessageError(Exception):
    """A frame that cannot be trusted; the connection it came from must be reset."""


class BadLengthError(SimpleMessageError):
    def __init__(self, length: int, expected: int | None = None, msg_type: int | None = None) -> None:
        self.length = length
        self.expected = expected
        self.msg_type = msg_type
        if expected is None:
            text = f"frame length {length} outside [{HEADER.size}, {MAX_FRAME_LENGTH}]"
        else:
            text = f"frame length {length} for msg_type {msg_type}, expected {expected}"
        super().__init__(text)


class UnknownMessageTypeError(SimpleMessageError):
    def __init__(self, msg_type: int) -> None:
        self.msg_type = msg_type
        super().__init__(f"unknown or unsupported msg_type {msg_type}")


class BadCommTypeError(SimpleMessageError):
    def __init__(self, comm_type: int) -> None:
        self.comm_type = comm_type
        super().__init__(f"bad comm_type {comm_type}")


class BadReplyCodeError(SimpleMessageError):
    def __init__(self, reply_code: int) -> None:
        self.reply_code = reply_code
        super().__init__(f"bad reply_code {reply_code}")


class BadFieldError(SimpleMessageError):
    """A body field out of its domain (non-finite joint, tri-state not in {−1, 0, 1}, …)."""

    def __init__(self, field_name: str, value: object) -> None:
        self.field_name = field_name
        self.value = value
        super().__init__(f"bad value {value!r} for field {field_name}")


class ShortReadError(SimpleMessageError):
    """The stream ended inside a frame."""

    def __init__(self, got: int, expected: int) -> None:
        self.got = got
        self.expected = expected
        super().__init__(f"stream ended inside a frame: got {got} of {expected} bytes")


class ConnectionClosedError(SimpleMessageError):
    """The stream ended cleanly between frames (the peer closed the link)."""

    def __init__(self) -> None:
        super().__init__("connection closed by peer")


class DecoderPoisonedError(SimpleMessageError):
    def __init__(self) -> None:
        super().__init__("decoder used after an error: reset the connection")


# ----------------------------------------------------------------------------------------------------------
# Messages

Joints = tuple[float, ...]
_ZERO_JOINTS: Joints = (0.0,) * N_JOINTS_WIRE


def joints_from_q(q_rad: object) -> Joints:
    """Pad a 6-joint vector [rad] to the 10 wire slots (unused slots 0)."""
    values = [float(v) for v in q_rad]  # type: ignore[attr-defined]
    if len(values) > N_JOINTS_WIRE:
        raise ValueError(f"at most {N_JOINTS_WIRE} joints, got {len(values)}")
    return tuple(values) + (0.0,) * (N_JOINTS_WIRE - len(values))


@dataclass(frozen=True)
class JointPosition:
    """JOINT_POSITION (10): the controller's measured joints, on the state port as a TOPIC."""

    seq: int = 0
    joints: Joints = _ZERO_JOINTS
    """10 joint positions [rad]; an RX60 fills the first 6."""
    comm_type: CommType = CommType.TOPIC
    reply_code: ReplyCode = ReplyCode.INVALID

    msg_type = MsgType.JOINT_POSITION


@dataclass(frozen=True)
class JointTrajPt:
    """JOINT_TRAJ_PT (11): one trajectory point (request) or its acknowledgement (reply, rest zero)."""

    seq: int = 0
    joints: Joints = _ZERO_JOINTS
    """10 joint positions [rad]; an RX60 fills the first 6."""
    velocity: float = 0.0
    """Fraction of the nominal joint speeds, (0, 1] in a request; the driver moves at velocity·100 %."""
    duration: float = 0.0
    """Expected move time [s]; staubli_val3_driver ignores it."""
    comm_type: CommType = CommType.SERVICE_REQUEST
    reply_code: ReplyCode = ReplyCode.INVALID

    msg_type = MsgType.JOINT_TRAJ_PT


@dataclass(frozen=True)
class Status:
    """STATUS (13): the controller's state, on the state port about every 5th feedback cycle."""

    drives_powered: TriState = TriState.UNKNOWN
    e_stopped: TriState = TriState.UNKNOWN
    error_code: int = 0
    in_error: TriState = TriState.UNKNOWN
    in_motion: TriState = TriState.UNKNOWN
    mode: RobotMode = RobotMode.UNKNOWN
    motion_possible: TriState = TriState.UNKNOWN
    comm_type: CommType = CommType.TOPIC
    reply_code: ReplyCode = ReplyCode.INVALID

    msg_type = MsgType.STATUS


Message = JointPosition | JointTrajPt | Status

_BODY_BY_TYPE: dict[int, struct.Struct] = {
    MsgType.JOINT_POSITION: JOINT_POSITION_BODY,
    MsgType.JOINT_TRAJ_PT: JOINT_TRAJ_PT_BODY,
    MsgType.STATUS: STATUS_BODY,
}


def frame_length(msg_type: int) -> int:
    """The ``length`` prefix of a supported message type [bytes] (header + body)."""
    return HEADER.size + _BODY_BY_TYPE[msg_type].size


# ----------------------------------------------------------------------------------------------------------
# Encoding


def _check_joints(joints: Joints) -> None:
    if len(joints) != N_JOINTS_WIRE:
        raise ValueError(f"joints must have {N_JOINTS_WIRE} values, got {len(joints)}")
    for i, v in enumerate(joints):
        if not math.isfinite(v):
            raise ValueError(f"joint {i} is not finite: {v}")


def encode(msg: Message) -> bytes:
    """The full frame (prefix, header, body) of one message, little-endian."""
    if isinstance(msg, JointPosition):
        _check_joints(msg.joints)
        body = JOINT_POSITION_BODY.pack(msg.seq, *msg.joints)
    elif isinstance(msg, JointTrajPt):
        _check_joints(msg.joints)
        if not (math.isfinite(msg.velocity) and math.isfinite(msg.duration)):
            raise ValueError("velocity and duration must be finite")
        body = JOINT_TRAJ_PT_BODY.pack(msg.seq, *msg.joints, msg.velocity, msg.duration)
    elif isinstance(msg, Status):
        body = STATUS_BODY.pack(
            msg.drives_powered,
            msg.e_stopped,
            msg.error_code,
            msg.in_error,
            msg.in_motion,
            msg.mode,
            msg.motion_possible,
        )
    else:
        raise TypeError(f"not a simple_message: {msg!r}")
    header = HEADER.pack(msg.msg_type, msg.comm_type, msg.reply_code)
    return PREFIX.pack(len(header) + len(body)) + header + body


# ----------------------------------------------------------------------------------------------------------
# Decoding


def _check_length_prefix(length: int) -> None:
    if length < HEADER.size or length > MAX_FRAME_LENGTH:
        raise BadLengthError(length)


def _tri(name: str, v: int) -> TriState:
    try:
        return TriState(v)
    except ValueError:
        raise BadFieldError(name, v) from None


def _finite_joints(raw: tuple[float, ...]) -> Joints:
    for i, v in enumerate(raw):
        if not math.isfinite(v):
            raise BadFieldError(f"joints[{i}]", v)
    return tuple(raw)


def decode_frame(frame: bytes) -> Message:
    """One message from HEADER + BODY (the ``length`` bytes after the prefix)."""
    length = len(frame)
    _check_length_prefix(length)
    msg_type, comm_type, reply_code = HEADER.unpack_from(frame, 0)
    body_struct = _BODY_BY_TYPE.get(msg_type)
    if body_struct is None:
        raise UnknownMessageTypeError(msg_type)
    if length != HEADER.size + body_struct.size:
        raise BadLengthError(length, HEADER.size + body_struct.size, msg_type)
    try:
        comm = CommType(comm_type)
    except ValueError:
        raise BadCommTypeError(comm_type) from None
    try:
        reply = ReplyCode(reply_code)
    except ValueError:
        raise BadReplyCodeError(reply_code) from None
    fields = body_struct.unpack_from(frame, HEADER.size)
    if msg_type == MsgType.JOINT_POSITION:
        return JointPosition(seq=fields[0], joints=_finite_joints(fields[1:]), comm_type=comm, reply_code=reply)
    if msg_type == MsgType.JOINT_TRAJ_PT:
        velocity, duration = fields[-2], fields[-1]
        if not math.isfinite(velocity):
            raise BadFieldError("velocity", velocity)
        if not math.isfinite(duration):
            raise BadFieldError("duration", duration)
        return JointTrajPt(
            seq=fields[0],
            joints=_finite_joints(fields[1:-2]),
            velocity=velocity,
            duration=duration,
            comm_type=comm,
            reply_code=reply,
        )
    drives, estop, error_code, in_error, in_motion, mode, possible = fields
    try:
        robot_mode = RobotMode(mode)
    except ValueError:
        raise BadFieldError("mode", mode) from None
    return Status(
        drives_powered=_tri("drives_powered", drives),
        e_stopped=_tri("e_stopped", estop),
        error_code=error_code,
        in_error=_tri("in_error", in_error),
        in_motion=_tri("in_motion", in_motion),
        mode=robot_mode,
        motion_possible=_tri("motion_possible", possible),
        comm_type=comm,
        reply_code=reply,
    )


@dataclass
class FrameDecoder:
    """Incremental decoder: :meth:`feed` bytes as they arrive, get whole messages back.

    The length prefix is validated before its frame is awaited, so a bad length fails at once instead of
    waiting for up to 2 GiB. After any error the decoder is poisoned (every later call raises).
    """

    _buffer: bytearray = field(default_factory=bytearray)
    _failed: bool = False

    def feed(self, data: bytes) -> list[Message]:
        if self._failed:
            raise DecoderPoisonedError()
        self._buffer += data
        out: list[Message] = []
        try:
            while len(self._buffer) >= PREFIX.size:
                (length,) = PREFIX.unpack_from(self._buffer, 0)
                _check_length_prefix(length)
                if len(self._buffer) >= PREFIX.size + HEADER.size:
                    (msg_type,) = struct.unpack_from("<i", self._buffer, PREFIX.size)
                    if msg_type not in _BODY_BY_TYPE:
                        raise UnknownMessageTypeError(msg_type)
                if len(self._buffer) < PREFIX.size + length:
                    break
                frame = bytes(self._buffer[PREFIX.size : PREFIX.size + length])
                del self._buffer[: PREFIX.size + length]
                out.append(decode_frame(frame))
        except SimpleMessageError:
            self._failed = True
            self._buffer.clear()
            raise
        return out

    def close(self) -> None:
        """End of stream: raises :class:`ShortReadError` if a partial frame is left."""
        if self._buffer:
            got = len(self._buffer)
            expected = PREFIX.size
            if got >= PREFIX.size:
                (length,) = PREFIX.unpack_from(self._buffer, 0)
                expected = PREFIX.size + length
            self._failed = True
            self._buffer.clear()
            raise ShortReadError(got, expected)

    @property
    def pending_bytes(self) -> int:
        return len(self._buffer)


async def read_message(reader: asyncio.StreamReader) -> Message:
    """Read exactly one frame from a stream.

    Raises :class:`ConnectionClosedError` on a clean end between frames, :class:`ShortReadError` inside one,
    and the other :class:`SimpleMessageError` subclasses on a bad frame (nothing after it can be trusted).
    """
    try:
        prefix = await reader.readexactly(PREFIX.size)
    except asyncio.IncompleteReadError as e:
        if not e.partial:
            raise ConnectionClosedError() from None
        raise ShortReadError(len(e.partial), PREFIX.size) from None
    (length,) = PREFIX.unpack(prefix)
    _check_length_prefix(length)
    try:
        frame = await reader.readexactly(length)
    except asyncio.IncompleteReadError as e:
        raise ShortReadError(PREFIX.size + len(e.partial), PREFIX.size + length) from None
    return decode_frame(frame)
