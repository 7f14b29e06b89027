"""The seven OPW parameters of an ortho-parallel arm with a spherical wrist, and the RX60's.

Brandstötter, Angerer, Hofbaur, "An analytical solution of the inverse kinematics problem of industrial
serial manipulators with an ortho-parallel basis and a spherical wrist", Austrian Robotics Workshop 2014
(the "OPW" method of ROS-Industrial's ``opw_kinematics``). At the internal zero the arm points straight up
(+z); joint axes z, y, y, z, y, z. The chain in the internal joint angles θ is

    T_base_flange = Rz(θ1) · Tr(a1, b, c1) · Ry(θ2) · Tr(0, 0, c2) · Ry(θ3) · Tr(a2, 0, 0) · Rz(θ4)
                    · Tr(0, 0, c3) · Ry(θ5) · Tr(0, 0, c4) · Rz(θ6)

and a robot's joints relate to it as ``q = (θ + offsets) · sign_corrections`` (the opw_kinematics convention).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class OpwParameters:
    """Geometry of an OPW arm [m] and the map from the internal angles to the robot's joints."""

    a1: float
    """Shoulder offset along x from axis 1 to axis 2 [m]."""
    a2: float
    """Elbow offset along x between the forearm line and axis 3 [m]."""
    b: float
    """Lateral offset along y between the axis-1 and axis-4 lines [m] (sign as in the chain above)."""
    c1: float
    """Mounting face to axis 2 (shoulder height) [m]."""
    c2: float
    """Axis 2 to axis 3 (upper arm) [m]."""
    c3: float
    """Axis 3 to axis 5 (forearm) [m]."""
    c4: float
    """Axis 5 to the flange [m]."""
    offsets: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    """Added to the internal angle before the sign correction, (6,) [rad]."""
    sign_corrections: tuple[int, int, int, int, int, int] = (1, 1, 1, 1, 1, 1)
    """±1 per joint: the robot's joint turns with (+1) or against (−1) the internal axis."""

    def __post_init__(self) -> None:
        lengths = (self.a1, self.a2, self.b, self.c1, self.c2, self.c3, self.c4)
        if not all(math.isfinite(x) for x in lengths):
            raise ValueError(f"OPW lengths must be finite, got {lengths}")
        if self.c2 <= 0.0 or math.hypot(self.a2, self.c3) <= 0.0:
            raise ValueError("OPW arm needs c2 > 0 and a forearm (a2, c3) of non-zero length")
        if len(self.offsets) != 6 or not all(math.isfinite(x) for x in self.offsets):
            raise ValueError(f"offsets must be 6 finite angles [rad], got {self.offsets}")
        if len(self.sign_corrections) != 6 or any(s not in (1, -1) for s in self.sign_corrections):
            raise ValueError(f"sign_corrections must be 6 values of ±1, got {self.sign_corrections}")


RX60_OPW = OpwParameters(a1=0.0, a2=0.0, b=0.049, c1=0.341, c2=0.290, c3=0.310, c4=0.065)
"""The Staubli RX60 of ``robots/description/rx60.urdf`` (manual D28045004E §2.5): the URDF's chain is the OPW
chain with a1 = a2 = 0 and b = +0.049 m along +y, so offsets are 0 and signs +1 (checked against pinocchio's
FK of the URDF in tests/robots/kinematics/test_opw_inverse_kinematics.py; flange at (0, 0.049, 1.006) at
q = 0)."""
