"""What a gripper reports: the one vocabulary of the handover (the core) and the backends (the service)."""

from __future__ import annotations

import enum


class GripperState(enum.StrEnum):
    """Pneumatic parallel gripper: only the end states are confirmed positions."""

    OPEN = "open"
    CLOSING = "closing"
    CLOSED = "closed"
    OPENING = "opening"
    UNKNOWN = "unknown"
