"""The /ws/teleop protocol (docs/teleop-protocol.md): pydantic models of every message and the error codes.

Client → server messages are a discriminated union on ``"type"``; unknown fields are errors, floats must
be finite JSON numbers (no strings, no booleans, no NaN/Infinity), vectors have exact lengths, and a
quaternion must be non-zero (it is normalised, order w, x, y, z). Server → client messages are plain
dicts built by the service (``state``) or the models here (``welcome``, ``error``).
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
    return {"type": "error", "code": str(code), "message": message}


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
