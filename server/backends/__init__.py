"""Arm backends: the ArmBackend interface, the simulated RX60, and the val3 TCP backend (its own package).

:func:`make_backend` builds the backend a robot's config names (``robot.backend.kind``).
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from config.schema import GripperConfig, RobotConfig, SimBackendConfig, Val3BackendConfig
from server.backends.arm_backend import ArmBackend
from server.backends.joint_limits import HasJointLimits, JointLimits
from server.backends.sim_backend import SimBackend

__all__ = ["ArmBackend", "JointLimits", "SimBackend", "make_backend"]


def make_backend(
    robot: RobotConfig,
    arm: HasJointLimits,
    gripper: GripperConfig,
    comm_period_s: float,
    *,
    gripper_closed: bool = False,
    q_initial: npt.ArrayLike | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> ArmBackend:
    """The backend for ``robot``: ``sim`` → :class:`SimBackend`, ``val3`` → ``Val3Backend`` (imported lazily).

    ``arm`` supplies the limits (an ``ArmModel`` or a :class:`JointLimits`); ``gripper_closed`` starts the
    simulated gripper closed (the robot holding the object at start-up); ``q_initial`` (6,) [rad] is where a
    simulated arm starts (default ``robot.home_q``; a real arm is where it is); ``clock`` [s] is a simulated
    arm's and its gripper's monotonic clock (a real arm's backend keeps the wall clock of its link).
    """
    cfg = robot.backend
    if isinstance(cfg, SimBackendConfig):
        return SimBackend(
            robot.id,
            cfg,
            q_initial=np.asarray(robot.home_q if q_initial is None else q_initial, dtype=np.float64),
            q_lower=arm.q_lower,
            q_upper=arm.q_upper,
            v_max=arm.v_max,
            gripper=gripper,
            comm_period_s=comm_period_s,
            gripper_closed=gripper_closed,
            clock=clock,
            a_max=getattr(arm, "a_max", None),
        )
    if isinstance(cfg, Val3BackendConfig):
        module = importlib.import_module("server.backends.val3.val3_backend")
        backend: ArmBackend = module.Val3Backend(
            robot.id,
            cfg,
            q_lower=arm.q_lower,
            q_upper=arm.q_upper,
            v_max=arm.v_max,
            gripper=gripper,
            comm_period_s=comm_period_s,
        )
        return backend
    raise ValueError(f"{robot.id}: unknown backend kind {getattr(cfg, 'kind', cfg)!r}")
