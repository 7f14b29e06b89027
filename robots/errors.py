"""The one exception base of the algorithm core; each package subclasses it with the data a caller needs."""

from __future__ import annotations


class VirtualRobotError(Exception):
    """Base of every error raised by ``robots``."""
