"""Errors of the collision scene: one base, subclasses carry what the caller needs to fix the input.

(``docs/architecture.md`` names a project-wide ``robots.errors.VirtualRobotError``; until it exists the base
here derives from ``ValueError`` so callers can catch bad input the usual way.)
"""

from __future__ import annotations


class CollisionSceneError(ValueError):
    """Base of every error raised by :mod:`robots.collision`. Nothing in the scene changed."""


class UnknownObstacleError(CollisionSceneError):
    """An obstacle name that the scene does not hold."""

    def __init__(self, name: str, known: tuple[str, ...]) -> None:
        super().__init__(f"no obstacle named {name!r}; the scene has {list(known)}")
        self.name = name
        self.known = known


class InvalidPoseError(CollisionSceneError):
    """A pose that is not a finite rigid transform (4, 4) with an orthonormal, right-handed rotation."""

    def __init__(self, what: str, reason: str) -> None:
        super().__init__(f"{what}: {reason}")
        self.what = what
        self.reason = reason


class ShapeMismatchError(CollisionSceneError):
    """An array argument whose shape does not fit the others (e.g. segments vs radii)."""

    def __init__(self, what: str, expected: str, got: tuple[int, ...]) -> None:
        super().__init__(f"{what} must have shape {expected}, got {got}")
        self.what = what
        self.expected = expected
        self.got = got


class MeshLoadError(CollisionSceneError):
    """A mesh obstacle whose file could not be read."""

    def __init__(self, name: str, path: str, reason: str) -> None:
        super().__init__(f"mesh obstacle {name!r}: cannot load {path!r}: {reason}")
        self.name = name
        self.path = path
        self.reason = reason
