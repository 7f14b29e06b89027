"""The interface every RX60 backend implements (simulated, or TCP to a CS8 running staubli_val3_driver).

The service calls :meth:`ArmBackend.send_joint_command` once per communication period T_c with a command that
the safety guard (:mod:`robots.safety`) has already checked against position limits, speed limits and the
collision scene. A backend never invents motion: with no new command it holds the last one; on
:meth:`ArmBackend.hold` it stops where it is.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.kinematics.gripper_state import GripperState  # the core's; the backends report it


@dataclass(frozen=True)
class BackendStatus:
    """What the service and the operator need to know about one arm's link."""

    connected: bool
    """The link to the arm (or its simulation) is up."""
    faulted: bool
    """The arm must not be selected nor commanded until the fault clears."""
    reason: str | None = None
    """Why it is faulted or disconnected, for the operator."""
    last_feedback_time_s: float | None = None
    """Monotonic time of the last measured-joint report [s]."""
    in_motion: bool | None = None
    """The controller reports motion (None: unknown)."""


@dataclass(frozen=True)
class JointFeedback:
    """One measured-joint report."""

    q: npt.NDArray[np.float64]
    """Measured joint positions (6,) [rad], URDF zero."""
    time_s: float
    """Monotonic time at which it was received [s]."""


class Gripper(abc.ABC):
    """The tool's own small interface (the val3 driver has no gripper message: a real cell wires it to I/O)."""

    @abc.abstractmethod
    async def set_closed(self, closed: bool) -> None:
        """Start closing (True) or opening (False); returns at once, :attr:`state` tells progress."""

    @property
    @abc.abstractmethod
    def state(self) -> GripperState: ...


class BackendError(Exception):
    """A backend refused a call (nothing was sent); the service marks the arm faulted and holds."""


class ArmBackend(abc.ABC):
    """One arm. Implementations: :mod:`server.backends.sim_backend`, :mod:`server.backends.val3`."""

    robot_id: str
    gripper: Gripper
    supervises_feedback: bool = False
    """True: the backend faults itself (``status()``) when feedback stops, with its own timeout and its own
    allowance for stalls of this process; the service then does not apply its feedback-age rule."""
    brakes_with_the_controller: bool = False
    """True: its :meth:`hold` brakes along the controller's own stop (the synchronised stop at a_max of
    :mod:`robots.planning.joint_acceleration`), so during a latched hold the service sends it that stop's
    commands and the arm comes to rest on the controller's last one. False (a real controller): after STOP the
    service sends nothing; the arm brakes with the controller's own profile."""

    @abc.abstractmethod
    async def start(self) -> None:
        """Connect (or start simulating); returns once the first feedback arrived or the link failed."""

    @abc.abstractmethod
    async def stop(self) -> None:
        """Hold, then close the link and end every task of this backend."""

    @abc.abstractmethod
    async def send_joint_command(self, q_rad: npt.NDArray[np.float64]) -> None:
        """Stream one guarded joint target (6,) [rad], called every T_c; never blocks the loop for long."""

    @abc.abstractmethod
    async def hold(self) -> None:
        """Stop where the arm is now (val3: JOINT_TRAJ_PT seq −4 STOP); new commands resume motion."""

    @abc.abstractmethod
    def feedback(self) -> JointFeedback | None:
        """The latest measured joints, or None before the first report."""

    @abc.abstractmethod
    def status(self) -> BackendStatus:
        """Link state now."""
