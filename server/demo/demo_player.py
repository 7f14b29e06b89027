"""Built-in operator trajectories played as twist commands through the operator's own path.

The player takes the operator slot (a human operator then gets ``operator_taken``) and sends one twist every
T_c with :meth:`VirtualRobotService.handle_command`, exactly as a WebSocket operator would, so every check
(speed caps, reach, hold) applies. Trajectories:

- ``pipe``: the object orbits the axis of the obstacle named ``pipe`` (two full turns), turning with the
  orbit so the same face keeps looking at the pipe: ω = ω·a, v = ω × (p − c) (a the pipe axis, c its
  centre);
- ``inspection``: the cube turns in place about the world z axis, +π/2 then back to −π/2 and so on, in front
  of the camera.

Speeds are half the server's caps (the lead tunes them to the cells).
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from config.schema import CylinderObstacle
from robots.geometry.se3 import quat_to_matrix
from server.teleop.messages import ProtocolError, TwistCommand
from server.virtual_robot_service import VirtualRobotService

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]
TwistAt = Callable[[float, Array], tuple[Array, Array]]
"""(time since start [s], object position (3,) [m]) -> (linear [m/s], angular [rad/s]); empty when done."""

DEMOS = ("pipe", "inspection")


def pipe_orbit(service: VirtualRobotService, *, turns: float = 2.0) -> tuple[TwistAt, float]:
    """Orbit about the pipe's axis: (twist function, duration [s])."""
    pipe = next((o for o in service.cell.obstacles if o.name == "pipe"), None)
    if not isinstance(pipe, CylinderObstacle):
        raise ValueError("the pipe demo needs a cylinder obstacle named 'pipe'")
    centre = np.asarray(pipe.pose.position)
    axis = quat_to_matrix(pipe.pose.orientation)[:, 2]
    p0 = service.target.position
    radius = float(np.linalg.norm(np.cross(axis, p0 - centre)))
    srv = service.cell.server
    rate = 0.5 * min(srv.max_linear_speed / max(radius, 1e-3), srv.max_angular_speed)  # [rad/s]
    omega = rate * axis

    def twist(_t: float, p: Array) -> tuple[Array, Array]:
        return np.cross(omega, p - centre), omega

    return twist, turns * 2.0 * math.pi / rate


def inspection_sweep(service: VirtualRobotService, *, sweeps: int = 4) -> tuple[TwistAt, float]:
    """Turn the cube about world z: 0 → +π/2 → −π/2 → … (twist function, duration [s])."""
    rate = 0.5 * service.cell.server.max_angular_speed
    quarter = (math.pi / 2.0) / rate

    def twist(t: float, _p: Array) -> tuple[Array, Array]:
        # triangle wave: +rate for one quarter, then alternate −rate / +rate over half turns
        phase = (t - quarter) / (2.0 * quarter)
        sign = 1.0 if t < quarter or math.floor(phase) % 2 == 1 else -1.0
        return np.zeros(3), np.array([0.0, 0.0, sign * rate])

    return twist, quarter + sweeps * 2.0 * quarter


class DemoPlayer:
    """Plays one trajectory as the operator."""

    def __init__(self, service: VirtualRobotService, twist_at: TwistAt, duration_s: float, name: str) -> None:
        self.service = service
        self.twist_at = twist_at
        self.duration_s = duration_s
        self.name = name

    @classmethod
    def for_cell(cls, service: VirtualRobotService, name: str) -> DemoPlayer:
        if name == "pipe":
            twist, duration = pipe_orbit(service)
        elif name == "inspection":
            twist, duration = inspection_sweep(service)
        else:
            raise ValueError(f"unknown demo {name!r}; built-in: {', '.join(DEMOS)}")
        return cls(service, twist, duration, name)

    def start(self) -> asyncio.Task[None]:
        return asyncio.create_task(self.run(), name=f"demo-{self.name}")

    async def run(self) -> None:
        if not self.service.claim_operator(self):
            raise RuntimeError("an operator is already connected")
        period = self.service.comm_period_s
        try:
            with_hold = self.service.held
            if with_hold and self.service.core is not None:
                self.service.resume()
            t0 = time.monotonic()
            k = 0
            while (t := time.monotonic() - t0) < self.duration_s:
                linear, angular = self.twist_at(t, self.service.target.position)
                try:
                    self.service.handle_command(
                        TwistCommand(type="twist", linear=tuple(linear), angular=tuple(angular))
                    )
                except ProtocolError as e:
                    logger.debug("demo twist refused: %s", e.message)
                k += 1
                await asyncio.sleep(max(0.0, t0 + k * period - time.monotonic()))
            logger.info("demo %s finished after %.1f s", self.name, self.duration_s)
        finally:
            self.service.release_operator(self, reason=f"demo {self.name} ended")
