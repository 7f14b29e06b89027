"""The one exception base of the algorithm core; each package subclasses it with the data a caller needs."""

from __future__ import annotations


class VirtualRobotError(Exception):
    """Base of every error raised by :mod:`robots`."""


class ModelError(VirtualRobotError):
    """A robot description (URDF + cell config) that the kinematics cannot use; raised at load time."""

    def __init__(self, robot_id: str, reason: str) -> None:
        super().__init__(f"robot {robot_id!r}: {reason}")
        self.robot_id = robot_id
        """Robot whose description is wrong."""
        self.reason = reason
        """What is wrong, for the operator."""


class InvalidInputError(VirtualRobotError, ValueError):
    """An argument of the wrong shape, or not finite; nothing was computed."""

    def __init__(self, argument: str, reason: str) -> None:
        super().__init__(f"{argument}: {reason}")
        self.argument = argument
        """Name of the offending argument."""
        self.reason = reason
