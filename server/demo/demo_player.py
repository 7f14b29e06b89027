"""Built-in operator trajectories played as twist commands through the operator's own path.

The player takes the operator slot (a human operator then gets ``operator_taken``) and sends one twist every
T_c with the service's ``handle_command``, exactly as a WebSocket operator would, so every check
(speed caps, reach, hold) applies. Trajectories:

- ``pipe``: the object orbits the axis of the obstacle named ``pipe`` (two full turns of the target, counted by
  its angle about the axis, not by a clock), over the top first,
  keeping its orientation (like a tape roll carried around the pipe): v = ω × (p − c), ω = −rate·a (a the
  pipe axis, c its centre), no angular velocity. The cell is laid out so that each arm covers its own side
  and the arcs above and below the pipe (tests/cells/test_cells_need_both_arms.py);
- ``inspection``: the cube turns continuously about the world z axis in front of the camera, two full turns
  (720°, counted by the target's angle about z), never turning back: when the arms cannot follow, the object
  stops and the service holds it, or slows the operator down (``OperatorTarget.speed_scale``), in plain view.

Rates are chosen so that every handover window of the shipped cells (the arc where both arms can hold the
object) lasts at least ~2.5 s: 0.3 rad/s about the pipe, 0.25 rad/s for the inspection turn.

The inspection demo is not paced (issue 11): it sends its twist every period whatever the arms do; the only
pacing is the service's own (the target never runs more than the lead bound ahead of the object, the speed
scale). The pipe demo is still paced like a human operator watching the state: while the Virtual Robot holds
the object still, or the object lags the target by more than ``LAG_M`` / ``LAG_RAD``, it sends a zero twist
(``paced=False`` plays it unpaced, as the task table's pipe orbits do). Either way, while the target is stuck at
the edge of what the free arms reach the player keeps pushing the same twist; the demo's clock is the time its
twists moved the target, and ``MAX_WAIT_S`` in a row without the target moving gives up (short waits along the
way, a loaded host's lag, do not add up to giving up). How the demo ended is the reason of the hold it leaves
behind (``demo pipe finished …`` / ``demo pipe gave up …``).

Also like that operator, it presses *resume* after a hold for a feedback silence that is over: when the
service has been held for ``RESUME_AFTER_S`` because an arm's feedback went silent, and no arm is faulted any
more (on a loaded host a silence of a few ticks latches a hold even though every stream is back a tick later).
The service's own :meth:`~server.virtual_robot_service.VirtualRobotService.resume` still refuses while it is
unsafe (a faulted holder, a dead selection worker); every other hold (the operator's, a fault still present,
an internal error, a dead worker) is left to a human.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from config.schema import CylinderObstacle
from robots.geometry.se3 import pose_error, poses_differ, quat_conjugate, quat_log, quat_multiply, quat_to_matrix
from server.service_api import ServiceApi
from server.teleop.messages import ProtocolError, TwistCommand

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]
TwistAt = Callable[[float, Array], tuple[Array, Array]]
"""(time since start [s], object position (3,) [m]) -> (linear [m/s], angular [rad/s]); empty when done."""

DEMOS = ("pipe", "inspection")
PIPE_ORBIT_RATE = 0.3
"""Angular rate of the pipe orbit [rad/s] (0.06 m/s on the 0.2 m orbit)."""
INSPECTION_TURN_RATE = 0.25
"""Turn rate of the inspection sweep [rad/s]."""
LAG_M = 0.004
"""The player waits while the object is farther than this from the target [m]."""
LAG_RAD = 0.03
"""... or rotated more than this from it [rad]."""
INSPECTION_TURNS = 2.0
"""The inspection demo turns the cube this many times about z [1]."""
MAX_WAIT_S = 30.0
"""A demo whose target has not moved for this long in a row gives up (the service holds; the reason is in its
state) [s]."""
RESUME_AFTER_S = 0.5
"""A service hold whose faults have all cleared is resumed by the player after this long [s] (see module)."""


def pipe_orbit(service: ServiceApi, *, turns: float = 2.0) -> tuple[TwistAt, float]:
    """Orbit about the pipe's axis: (twist function, duration [s])."""
    pipe = next((o for o in service.cell.obstacles if o.name == "pipe"), None)
    if not isinstance(pipe, CylinderObstacle):
        raise ValueError("the pipe demo needs a cylinder obstacle named 'pipe'")
    centre = np.asarray(pipe.pose.position)
    axis = quat_to_matrix(pipe.pose.orientation)[:, 2]
    p0 = service.target.position
    radius = float(np.linalg.norm(np.cross(axis, p0 - centre)))
    srv = service.cell.server
    rate = min(PIPE_ORBIT_RATE, 0.5 * srv.max_linear_speed / max(radius, 1e-3))  # [rad/s]
    omega = -rate * axis  # over the top first from the −y side
    zero = np.zeros(3)

    def twist(_t: float, p: Array) -> tuple[Array, Array]:
        # v = ω × (p − c), re-centred on the orbit radius each tick so that integration drift does not grow
        r = p - centre
        r_perp = r - axis * float(axis @ r)
        dist = float(np.linalg.norm(r_perp))
        v = np.cross(omega, r_perp)
        if dist > 1e-6:
            v = v + (radius - dist) / dist * r_perp * 2.0  # [m/s] pulls back onto the circle (gain 2/s)
        return v, zero

    return twist, turns * 2.0 * math.pi / rate


ORBIT_OVERSHOOT_RAD = 0.1
"""The pipe demo's target goes this much past the full turns, so that the object, which follows it within
``LAG_M``, has made them too [rad]."""


class OrbitAngle:
    """How far the operator's target has gone round the pipe's axis [rad], accumulated (unwrapped) at each call;
    the pipe demo is done after ``turns`` full turns of it, whatever its clock says."""

    def __init__(self, service: ServiceApi, *, turns: float = 2.0) -> None:
        pipe = next(o for o in service.cell.obstacles if o.name == "pipe")
        self._service = service
        self._centre = np.asarray(pipe.pose.position, dtype=np.float64)
        R = quat_to_matrix(pipe.pose.orientation)
        self._u, self._v = R[:, 0], R[:, 1]  # the plane normal to the pipe's axis (its local z)
        self.goal_rad = turns * 2.0 * math.pi + ORBIT_OVERSHOOT_RAD
        self.angle_rad = 0.0
        self._last = self._angle()

    def _angle(self) -> float:
        r = self._service.target.position - self._centre
        return math.atan2(float(r @ self._v), float(r @ self._u))

    def __call__(self) -> bool:
        a = self._angle()
        self.angle_rad += math.remainder(a - self._last, 2.0 * math.pi)  # signed: a step back undoes progress
        self._last = a
        return abs(self.angle_rad) >= self.goal_rad


def inspection_turn(service: ServiceApi, *, turns: float = INSPECTION_TURNS) -> tuple[TwistAt, float]:
    """Turn the cube about world z at ``INSPECTION_TURN_RATE``, never back: (twist function, duration [s])."""
    rate = min(INSPECTION_TURN_RATE, 0.5 * service.cell.server.max_angular_speed)
    linear, angular = np.zeros(3), np.array([0.0, 0.0, rate])

    def twist(_t: float, _p: Array) -> tuple[Array, Array]:
        return linear, angular

    return twist, turns * 2.0 * math.pi / rate


class TurnAngle:
    """How far the operator's target has turned about a world axis [rad], accumulated (signed) at each call;
    the inspection demo is done after ``turns`` full turns of it, whatever its clock says."""

    def __init__(self, service: ServiceApi, axis: Array, *, turns: float = INSPECTION_TURNS) -> None:
        self._service = service
        self._axis = np.asarray(axis, dtype=np.float64) / float(np.linalg.norm(axis))
        self.goal_rad = turns * 2.0 * math.pi
        self.angle_rad = 0.0
        self._last = service.target.orientation_wxyz

    def __call__(self) -> bool:
        q = self._service.target.orientation_wxyz
        # world-frame rotation since the last call, short arc: q = exp(r) ⊗ q_last
        rel = quat_multiply(q, quat_conjugate(self._last))
        if rel[0] < 0.0:
            rel = -rel
        self.angle_rad += float(quat_log(rel) @ self._axis)
        self._last = q
        return abs(self.angle_rad) >= self.goal_rad


class DemoPlayer:
    """Plays one trajectory as the operator."""

    def __init__(
        self,
        service: ServiceApi,
        twist_at: TwistAt,
        duration_s: float,
        name: str,
        *,
        paced: bool = True,
        done: Callable[[], bool] | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.service = service
        self.clock: Callable[[], float] = service.clock if clock is None else clock
        """The monotonic clock :meth:`run` paces on [s] (default: the service's, itself ``time.monotonic``)."""
        self.done = done
        """Called once per period; True ends the demo (None: it ends after ``duration_s`` of its clock)."""
        self.twist_at = twist_at
        self.duration_s = duration_s
        self.name = name
        self.paced = paced
        """Send a zero twist while the object is held or lags (a human watching the state); False: the twist
        of the trajectory every period, whatever the arms do."""
        self.t = 0.0
        """Demo time [s]: advances only for periods in which the twist it sent moved the target."""
        self.waited_s = 0.0
        """Time without the target moving, in a row [s] (``MAX_WAIT_S`` gives up)."""
        self.waited_total_s = 0.0
        self.ending: str | None = None
        """How the demo ended (None while it plays): the reason of the hold it leaves behind."""
        self._held_for_s = 0.0
        self._sent_from: Array | None = None  # the target when the last twist was sent
        self._still_part = False

    @classmethod
    def for_cell(cls, service: ServiceApi, name: str) -> DemoPlayer:
        if name == "pipe":
            twist, duration = pipe_orbit(service)
            return cls(service, twist, duration, name, done=OrbitAngle(service))
        elif name == "inspection":
            twist, duration = inspection_turn(service)
            return cls(service, twist, duration, name, paced=False, done=TurnAngle(service, np.array([0, 0, 1.0])))
        else:
            raise ValueError(f"unknown demo {name!r}; built-in: {', '.join(DEMOS)}")
        return cls(service, twist, duration, name)

    def _object_follows(self) -> bool:
        """The Virtual Robot is not holding the object still and the object is with the target."""
        svc = self.service
        out = svc.last_output
        if svc.held or (out is not None and out.held):
            return False
        dp, dr = pose_error(svc.T_world_object, svc.target.T_world_target)
        return bool(dp <= LAG_M and dr <= LAG_RAD)

    def _resume_cleared_hold(self, held_for_s: float) -> bool:
        """Resume a service hold whose faults have cleared (see module); True when it resumed."""
        svc = self.service
        reason = svc.hold_reason
        transient = reason is not None and any(reason.startswith(f"{r.id} no feedback") for r in svc.cell.robots)
        if not transient or held_for_s < RESUME_AFTER_S or svc.faults:
            return False
        try:
            svc.resume()
        except ProtocolError as e:
            logger.debug("demo %s cannot resume yet: %s", self.name, e.message)
            return False
        logger.warning("demo %s resumed after a hold whose cause cleared: %s", self.name, reason)
        return True

    def start(self) -> asyncio.Task[None]:
        return asyncio.create_task(self.run(), name=f"demo-{self.name}")

    def play_period(self) -> bool:
        """One communication period of the demo: pace on the object, send this period's twist (or zero) through
        the operator's path. False, with :attr:`ending` set and nothing sent, once the demo is over.

        Called once per T_c: by :meth:`run` on the service's clock, by ``scripts/simulate_demo.py`` on a
        simulated one."""
        period = self.service.comm_period_s
        finished = self.done() if self.done is not None else self.t >= self.duration_s
        if finished or self.waited_s >= MAX_WAIT_S:
            self.ending = self._ending(finished)
            return False
        self._held_for_s = self._held_for_s + period if self.service.held else 0.0
        if self._resume_cleared_hold(self._held_for_s):
            self._held_for_s = 0.0
        T_target = np.array(self.service.target.T_world_target, dtype=np.float64)
        # credit the period only if the twist sent at its start moved the target: one refused, held, expired or
        # pushing against the workspace edge leaves the target where it was, and a clock that ran on would
        # "finish" the demo without the object going round
        if self._still_part or (
            self._sent_from is not None and poses_differ(self._sent_from, T_target, tol=1e-12)
        ):
            self.t += period
            self.waited_s = 0.0
        else:
            self.waited_s += period
            self.waited_total_s += period
        self._sent_from, self._still_part = None, False
        if not self.paced or self._object_follows():
            linear, angular = self.twist_at(self.t, self.service.target.position)
            self._still_part = not (np.any(linear) or np.any(angular))  # a still part of the trajectory
            self._sent_from = T_target
        else:
            linear, angular = np.zeros(3), np.zeros(3)
        try:
            self.service.handle_command(TwistCommand(type="twist", linear=tuple(linear), angular=tuple(angular)))
        except ProtocolError as e:
            logger.debug("demo twist refused: %s", e.message)
        return True

    def _ending(self, finished: bool) -> str:
        """The hold reason the demo leaves behind, logged."""
        if finished:
            ending = f"demo {self.name} finished: {self.t:.1f} s of motion, {self.waited_total_s:.1f} s waiting"
            logger.info("%s", ending)
            return ending
        target = self.service.target
        why = (
            self.service.hold_reason
            # the Virtual Robot holds the object still
            or (self.service.last_output.hold_reason if self.service.last_output is not None else None)
            or ("the target is at the edge of the workspace" if target.at_workspace_edge else None)
            or ("the target waits for the object (the arms do not follow)" if target.waiting_for_object else None)
        )
        ending = f"demo {self.name} gave up after {self.waited_s:.1f} s without the target moving: {why}"
        logger.warning("%s", ending)
        return ending

    async def run(self) -> None:
        """Play the demo on the service's clock, one :meth:`play_period` every T_c; the operator slot is given
        back (the service holds, with :attr:`ending` as the reason) when it ends or is cancelled."""
        if not self.service.claim_operator(self):
            raise RuntimeError("an operator is already connected")
        period = self.service.comm_period_s
        try:
            if self.service.held and self.service.core is not None:
                self.service.resume()
            t0 = self.clock()
            k = 0
            while self.play_period():
                k += 1
                await asyncio.sleep(max(0.0, t0 + k * period - self.clock()))
        finally:
            self.service.release_operator(self, reason=self.ending or f"demo {self.name} stopped")
