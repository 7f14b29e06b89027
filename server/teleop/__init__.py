"""The /ws/teleop WebSocket protocol: its messages (pydantic, in and out) and the client in the package."""

from server.teleop.client import (
    CommandRefusedError,
    ConnectionLostError,
    OperatorTakenError,
    ServerRefusedError,
    TeleopClient,
    TeleopClientError,
    TwistStream,
    UnauthorizedError,
)
from server.teleop.messages import (
    ErrorCode,
    ErrorMessage,
    Hello,
    HoldCommand,
    OperatorCommand,
    PoseCommand,
    ProtocolError,
    ResumeCommand,
    StateMessage,
    TwistCommand,
    Welcome,
    parse_client_message,
)

__all__ = [
    "CommandRefusedError",
    "ConnectionLostError",
    "ErrorCode",
    "ErrorMessage",
    "Hello",
    "HoldCommand",
    "OperatorCommand",
    "OperatorTakenError",
    "PoseCommand",
    "ProtocolError",
    "ResumeCommand",
    "ServerRefusedError",
    "StateMessage",
    "TeleopClient",
    "TeleopClientError",
    "TwistCommand",
    "TwistStream",
    "UnauthorizedError",
    "Welcome",
    "parse_client_message",
]
