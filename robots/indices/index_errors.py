"""Errors of the index computations (§III-B..E): bad input is refused with the data a caller needs.

``robots.errors.VirtualRobotError`` (docs/architecture.md) did not exist when this was written; these subclass
``ValueError`` so that a caller catching either works. When the package base lands, add it as a second base.
"""

from __future__ import annotations


class IndexInputError(ValueError):
    """An index function got an array of the wrong shape or with non-finite values.

    Attributes:
        argument: name of the offending argument.
        detail: what is wrong with it (expected vs. got).
    """

    def __init__(self, argument: str, detail: str) -> None:
        super().__init__(f"{argument}: {detail}")
        self.argument = argument
        self.detail = detail
