"""What the CS8 controller itself knows about an RX60: the manual's joint ranges and nominal joint speeds.

Source: ``shared/reference/rx60.md`` (Staubli D28045004E, §2.5). These are the controller's own limits (it
rejects points outside them), wider than the service's (the URDF's paper ∩ manual ranges), and the speeds that
``velocity = 1.0`` in a JOINT_TRAJ_PT means (VAL3 ``movej`` at 100 % of nominal speed).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

RX60_MANUAL_LOWER_RAD: npt.NDArray[np.float64] = np.array([-2.7925, -2.2253, -2.3475, -4.7124, -1.9111, -4.7124])
"""Manual joint ranges, lower ends [rad] (±160, ±127.5, ±134.5, ±270, −109.5, ±270 deg)."""
RX60_MANUAL_UPPER_RAD: npt.NDArray[np.float64] = np.array([2.7925, 2.2253, 2.3475, 4.7124, 2.1031, 4.7124])
"""Manual joint ranges, upper ends [rad] (… +120.5 deg on axis 5)."""
RX60_NOMINAL_SPEED_RAD_S: npt.NDArray[np.float64] = np.radians([287.0, 287.0, 319.0, 410.0, 320.0, 700.0])
"""Nominal joint speeds [rad/s] (287, 287, 319, 410, 320, 700 deg/s): 100 % in VAL3."""
