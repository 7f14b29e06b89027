"""The /ws/teleop protocol (docs/teleop-protocol.md): pydantic models of every message and the error codes.

Client → server messages are a discriminated union on ``"type"``; unknown fields are errors, floats must
be finite JSON numbers (no strings, no booleans, no NaN/Infinity), vectors have exact lengths, and a
quaternion must be non-zero (it is normalised, order w, x, y, z). Server → client messages are the models
here too (:class:`Welcome`, :class:`StateMessage`, :class:`ErrorMessage`): the service builds each message as
its dict and the tests validate every one it sends against these models; ``vrobot schema`` writes their JSON
Schema (:func:`protocol_json_schema`).
"""

from __future__ import annotations

import enum
import json
import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator

MAX_MESSAGE_BYTES = 4096
"""Longest client message accepted [bytes]."""

FiniteFloat = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]
Quat = tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat]


class ErrorCode(enum.StrEnum):
    """Every ``{"type": "error", "code": …}`` the server sends."""

    MALFORMED_JSON = "malformed_json"
    """The message is not a JSON object."""
    INVALID_MESSAGE = "invalid_message"
    """Unknown type, unknown/missing field, wrong type or length, non-finite number, zero quaternion."""
    TOO_LARGE = "too_large"
    """Longer than MAX_MESSAGE_BYTES."""
    HELLO_REQUIRED = "hello_required"
    """The first message must be a hello (and only the first)."""
    UNAUTHORIZED = "unauthorized"
    """Operator role asked without the right token; the connection is closed."""
    OPERATOR_TAKEN = "operator_taken"
    """Another operator is connected; this client continues as an observer."""
    READ_ONLY = "read_only"
    """An observer sent a command."""
    JUMP = "jump"
    """A pose command farther than server.max_step_m / max_step_rad from the current target."""
    UNREACHABLE = "unreachable"
    """No available arm reaches the pose with any free grasp."""
    TOO_FAST = "too_fast"
    """A twist above server.max_linear_speed / max_angular_speed."""
    HELD = "held"
    """Motion commands are refused while the Virtual Robot is held (send resume first)."""
    CANNOT_RESUME = "cannot_resume"
    """Resume refused (e.g. a faulted backend)."""


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Hello(_Message):
    type: Literal["hello"]
    role: Literal["operator", "observer"]
    token: Annotated[str, Field(strict=True, max_length=256)] | None = None


class PoseCommand(_Message):
    """Absolute target pose of the object in the world: position [m], orientation quaternion wxyz."""

    type: Literal["pose"]
    position: Vec3
    orientation: Quat

    @field_validator("orientation")
    @classmethod
    def _unit(cls, v: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        n = math.sqrt(sum(c * c for c in v))
        if not math.isfinite(n) or n < 1e-6:
            raise ValueError("orientation must be a non-zero quaternion [w, x, y, z]")
        w, x, y, z = (c / n for c in v)
        return (w, x, y, z)


class TwistCommand(_Message):
    """Object velocity in the world frame: linear [m/s], angular [rad/s] (about the object's origin)."""

    type: Literal["twist"]
    linear: Vec3
    angular: Vec3


class HoldCommand(_Message):
    type: Literal["hold"]


class ResumeCommand(_Message):
    type: Literal["resume"]


ClientMessage = Annotated[
    Hello | PoseCommand | TwistCommand | HoldCommand | ResumeCommand, Field(discriminator="type")
]
OperatorCommand = PoseCommand | TwistCommand | HoldCommand | ResumeCommand

_client_adapter: TypeAdapter[Hello | PoseCommand | TwistCommand | HoldCommand | ResumeCommand] = TypeAdapter(
    ClientMessage
)


class ProtocolError(Exception):
    """A message the server refuses; ``code`` and ``message`` go to the client as an error message."""

    def __init__(self, code: ErrorCode, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message

    def to_message(self) -> dict[str, Any]:
        return error_message(self.code, self.message)


def error_message(code: ErrorCode, message: str) -> dict[str, Any]:
    """The ``error`` message (:class:`ErrorMessage`) as the JSON object sent."""
    return ErrorMessage(code=code, message=message).model_dump(mode="json")


def _reject_constant(name: str) -> float:
    raise ValueError(f"non-finite number {name}")


AnyClientMessage = Hello | PoseCommand | TwistCommand | HoldCommand | ResumeCommand


def parse_client_message(text: str | bytes) -> AnyClientMessage:
    """Parse and validate one client message; raise :class:`ProtocolError` with a clear reason."""
    if len(text) > MAX_MESSAGE_BYTES:
        raise ProtocolError(ErrorCode.TOO_LARGE, f"message longer than {MAX_MESSAGE_BYTES} bytes")
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except ValueError as e:
        if "non-finite" in str(e):
            raise ProtocolError(ErrorCode.INVALID_MESSAGE, f"{e}: numbers must be finite") from None
        raise ProtocolError(ErrorCode.MALFORMED_JSON, f"not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise ProtocolError(ErrorCode.MALFORMED_JSON, "a message must be a JSON object")
    try:
        return _client_adapter.validate_python(data)
    except ValidationError as e:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc']) or '<message>'}: {err['msg']}" for err in e.errors()
        )
        raise ProtocolError(ErrorCode.INVALID_MESSAGE, problems) from None


class Welcome(_Message):
    """The server's answer to hello."""

    type: Literal["welcome"] = "welcome"
    role: Literal["operator", "observer"]
    cell: str
    robots: list[str]
    selection_period_s: float
    comm_period_s: float
    twist_timeout_s: float
    max_step_m: float
    max_step_rad: float
    max_linear_speed: float
    max_angular_speed: float
    protocol: int = 1


# ---------------------------------------------------------------------- server → client


class ErrorMessage(_Message):
    """A refused message or connection: nothing changed."""

    type: Literal["error"] = "error"
    code: ErrorCode
    message: str
    """What was wrong, for a person (field paths for invalid messages)."""


class PoseOut(_Message):
    """A pose in the world frame."""

    position: tuple[float, float, float]
    """[m]."""
    orientation: tuple[float, float, float, float]
    """Unit quaternion, w x y z."""


class TransferOut(_Message):
    """The handover in progress (phase ``none``: no transfer)."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    phase: Literal["none", "approach", "grasp", "release", "retreat"]
    from_id: str | None = Field(alias="from")
    """The arm giving the object."""
    to: str | None
    """The arm taking it."""


class RobotStateOut(_Message):
    """One arm in a ``state`` message; the indices are null until the first evaluation (and when not finite)."""

    id: str
    q: tuple[float, float, float, float, float, float]
    """Measured joints [rad] (URDF zero)."""
    grasp: int | None = Field(ge=0, le=5)
    """The cube face it holds or is evaluated on (+x, −x, +y, −y, +z, −z)."""
    holding: bool
    gripper: Literal["open", "closing", "closed", "opening", "unknown"]
    available: bool
    fault: str | None
    RJ: float | None
    """Joint-limit index, Eq. (2)."""
    Phi: float | None
    """Predictive dexterity, Eq. (8)."""
    CR: float | None
    """Collision risk index, Eq. (10)."""
    Reval: float | None
    """Eq. (11)."""
    Q: float | None
    """Decision value, Eq. (12)."""
    reason: str | None
    """Why it is not a candidate."""


class StateMessage(_Message):
    """Sent to every client every selection period (and by ``GET /api/state``)."""

    type: Literal["state"] = "state"
    cycle: int = Field(ge=0)
    time: float
    """Since the service started [s]."""
    active: str | None
    """The arm carrying the object."""
    transfer: TransferOut
    held: bool
    reason: str | None
    """Why it is held."""
    object: PoseOut
    target: PoseOut
    robots: list[RobotStateOut]
    operator_speed_scale: float | None = None
    """The operator's speed scale, when the service reports it."""


ServerMessage = Annotated[Welcome | StateMessage | ErrorMessage, Field(discriminator="type")]

server_message_adapter: TypeAdapter[Welcome | StateMessage | ErrorMessage] = TypeAdapter(ServerMessage)
"""Validates any message the server sends (tests, the client)."""


def protocol_json_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of the /ws/teleop protocol: ``client`` and ``server`` message unions."""
    client = _client_adapter.json_schema(ref_template="#/$defs/{model}")
    server = server_message_adapter.json_schema(ref_template="#/$defs/{model}", mode="serialization")
    defs = {**client.pop("$defs", {}), **server.pop("$defs", {})}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "Virtual Robot /ws/teleop protocol",
        "description": "docs/teleop-protocol.md; a message is a client or a server message.",
        "$defs": {**defs, "ClientMessage": client, "ServerMessage": server},
        "oneOf": [{"$ref": "#/$defs/ClientMessage"}, {"$ref": "#/$defs/ServerMessage"}],
    }
