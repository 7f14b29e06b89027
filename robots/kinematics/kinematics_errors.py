"""Errors of ``robots.kinematics``: bad input is refused with the rows and the reason, nothing is computed."""

from __future__ import annotations

from robots.errors import VirtualRobotError


class InvalidPoseError(VirtualRobotError, ValueError):
    """A pose that is not a finite rigid transform (or has the wrong shape).

    ``indices`` are the offending rows of the batch (empty for a shape error); ``reason`` says what is wrong.
    """

    def __init__(self, reason: str, indices: tuple[int, ...] = ()) -> None:
        self.reason = reason
        self.indices = indices
        shown = ", ".join(str(i) for i in indices[:10]) + (", …" if len(indices) > 10 else "")
        where = f" (rows {shown})" if indices else ""
        super().__init__(f"invalid pose{where}: {reason}")


class InvalidJointInputError(VirtualRobotError, ValueError):
    """Joint vectors, limits or weights with the wrong shape or non-finite values; ``reason`` says which."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(f"invalid joint input: {reason}")
