"""One arm's joint limits as the service may command them: position limits and speed limits.

Read from the robot's URDF (pinocchio) with the cell's overrides (``joint_lower``/``joint_upper``) and its
``speed_scale``. :class:`robots.kinematics.arm_model.ArmModel` exposes the same three attributes, so
either can be handed to :func:`server.backends.make_backend`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from config.schema import RobotConfig
from robots.kinematics.arm_model import acceleration_limits

Array = npt.NDArray[np.float64]


class HasJointLimits(Protocol):
    """Anything with the limits a backend needs (an ``ArmModel`` or :class:`JointLimits`)."""

    @property
    def q_lower(self) -> Array: ...
    @property
    def q_upper(self) -> Array: ...
    @property
    def v_max(self) -> Array: ...
    @property
    def a_max(self) -> Array: ...


@dataclass(frozen=True)
class JointLimits:
    """Position and speed limits of one arm."""

    q_lower: Array
    """(6,) lower position limits [rad]."""
    q_upper: Array
    """(6,) upper position limits [rad]."""
    v_max: Array
    """(6,) joint speed limits the service may command [rad/s] (nominal × speed_scale)."""
    a_max: Array
    """(6,) joint acceleration limits [rad/s²] (``arm_model.acceleration_limits``: inf when off)."""

    @classmethod
    def from_robot(cls, robot: RobotConfig) -> JointLimits:
        """Limits of ``robot``: its URDF's, narrowed by the cell's overrides, speeds × ``speed_scale``."""
        model = pin.buildModelFromUrdf(str(robot.urdf_path()))
        if model.nq != 6:
            raise ValueError(f"{robot.id}: URDF {robot.urdf} has {model.nq} joints, expected 6")
        lower = np.array(model.lowerPositionLimit, dtype=np.float64)
        upper = np.array(model.upperPositionLimit, dtype=np.float64)
        if robot.joint_lower is not None:
            lower = np.maximum(lower, np.asarray(robot.joint_lower, dtype=np.float64))
        if robot.joint_upper is not None:
            upper = np.minimum(upper, np.asarray(robot.joint_upper, dtype=np.float64))
        if np.any(lower >= upper):
            raise ValueError(f"{robot.id}: empty joint range, lower {lower} upper {upper}")
        v_nominal = np.array(model.velocityLimit, dtype=np.float64)
        return cls(
            q_lower=lower,
            q_upper=upper,
            v_max=v_nominal * robot.speed_scale,
            a_max=acceleration_limits(robot, v_nominal),
        )
