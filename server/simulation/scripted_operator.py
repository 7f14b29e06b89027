"""``ScriptedOperator``: an operator whose target pose is a sum of sinusoids, sent as ``pose`` messages every
communication period (``/ws/teleop``'s text, through :meth:`SimulatedSession.send`).

Used to check §V's analysis on a known spectrum (an operator whose fastest component is 1.3 Hz must give
T_s = 0.144 s) and to record sessions for ``vrobot tune``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robots.geometry.se3 import pose_to_position_quat, quat_multiply
from server.simulation.simulated_session import SimulatedSession

AXES = ("x", "y", "z", "rz")


@dataclass(frozen=True)
class SineComponent:
    """One component of the target's motion about its start pose: ``amplitude·sin(2π·frequency_hz·t)``."""

    axis: str
    """x, y, z (world translation [m]) or rz (rotation about the world's z [rad])."""
    amplitude: float
    """[m] or [rad]."""
    frequency_hz: float


class ScriptedOperator:
    """Sends one pose per :meth:`SimulatedSession.step` (its ``before_command`` hook); see the module."""

    def __init__(self, session: SimulatedSession, components: Sequence[SineComponent]) -> None:
        for c in components:
            if c.axis not in AXES:
                raise ValueError(f"axis {c.axis!r}: one of {', '.join(AXES)}")
        self.components = tuple(components)
        self.p0, self.q0 = pose_to_position_quat(session.service.target.T_world_target)
        self.refused = 0
        """Pose messages the service refused (a target it could not take)."""

    def pose_at(self, t_s: float) -> tuple[list[float], list[float]]:
        """(position [m], orientation wxyz) of the target at ``t_s`` [s]."""
        p = np.array(self.p0, dtype=np.float64)
        rz = 0.0
        for c in self.components:
            v = c.amplitude * math.sin(2.0 * math.pi * c.frequency_hz * t_s)
            if c.axis == "rz":
                rz += v
            else:
                p[AXES.index(c.axis)] += v
        q_rz = np.array([math.cos(rz / 2), 0.0, 0.0, math.sin(rz / 2)])
        q = quat_multiply(q_rz, self.q0)
        return [float(x) for x in p], [float(x) for x in q]

    def __call__(self, session: SimulatedSession) -> None:
        position, orientation = self.pose_at(session.now_s)
        if session.send(json.dumps({"type": "pose", "position": position, "orientation": orientation})):
            self.refused += 1


__all__ = ["AXES", "ScriptedOperator", "SineComponent"]
