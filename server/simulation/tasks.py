"""The task table's tasks (issue 11, item 8): what an operator asks of the Virtual Robot, never paced.

Each :class:`Task` is a cell, the object's intended path (poses sampled along the task, against which the
object's progress is measured) and an operator that sends one message per communication period T_c on its own
clock, whatever the arms do: it never waits for the object (the Virtual Robot may slow it down through
``operator_speed_scale``, and that is counted as slowdown). Turns, orbits and the carry send **twists**, the
message the shipped input devices (SpaceMouse, keyboard, the console) send, and whose integration the service's
speed scale slows directly; the random trajectories send **poses** at the 18 ms rate (a device sampling an
absolute pose), the operator's clock advancing at the speed scale the last state showed. (A pose stream of a
720° turn is not used: a target that lags more than 180° behind an absolute orientation would be sent the short
way round, backwards.)

- ``turn_±x``, ``turn_±y``, ``turn_±z`` (inspection): 720° about a world axis through the cube's centre at
  0.25 rad/s (the inspection demo's rate);
- ``orbit_top_fixed``, ``orbit_bottom_fixed``, ``orbit_top_turning``, ``orbit_bottom_turning`` (pipe): two
  turns about the pipe's axis at 0.3 rad/s (the pipe demo's rate and radius), v = ω × (p − c), over the top or
  under the pipe first, the object's orientation fixed or turning with the orbit (angular velocity ω);
- ``carry`` (inspection): the cube from the middle to R1's side, across to R2's side and back to the middle,
  at 0.06 m/s;
- ``random_<seed>`` (inspection): a seeded smooth 6-dof trajectory (two sinusoids per coordinate) inside the
  pair's workspace around the initial pose, 40 s.
"""

from __future__ import annotations

import itertools
import json
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from config.loader import load_cell
from config.schema import CellConfig, CylinderObstacle
from robots.geometry.se3 import (
    pose_matrix,
    pose_to_position_quat,
    quat_exp,
    quat_multiply,
    quat_to_matrix,
)

if TYPE_CHECKING:
    from server.simulation.simulated_session import SimulatedSession

Array = npt.NDArray[np.float64]

TURN_RATE = 0.25
"""Turn rate of the turn tasks [rad/s] (the inspection demo's)."""
TURN_ANGLE = 4.0 * math.pi
"""720° [rad]."""
ORBIT_RATE = 0.3
"""Angular rate of the pipe orbits [rad/s] (the pipe demo's)."""
ORBIT_TURNS = 2.0
CARRY_SPEED = 0.06
"""Speed of the carry [m/s]."""
CARRY_SIDE_M = 0.2
"""The carry goes this far toward each arm's base from the middle [m]."""
RANDOM_DURATION_S = 40.0
RANDOM_AMPLITUDE_M = (0.06, 0.2, 0.06)
"""Largest excursion of the random trajectories from the initial pose along world x, y, z [m]."""
RANDOM_AMPLITUDE_RAD = (0.4, 0.4, 1.0)
"""Largest rotation of the random trajectories about world x, y, z [rad]."""
RANDOM_FREQUENCY_HZ = (0.03, 0.08)
"""Range of the random trajectories' sinusoid frequencies [Hz]."""
SAMPLE_SPACING_RAD = math.radians(0.25)
"""Spacing of the sampled paths of the turns and orbits [rad]."""


def _twist(linear: Array, angular: Array) -> str:
    return json.dumps(
        {"type": "twist", "linear": [float(x) for x in linear], "angular": [float(x) for x in angular]}
    )


def _pose(T: Array) -> str:
    p, q = pose_to_position_quat(T)
    return json.dumps({"type": "pose", "position": [float(x) for x in p], "orientation": [float(x) for x in q]})


class Operator(ABC):
    """An operator that sends one message per T_c on its own clock (never waits for the arms)."""

    live = True
    """It can also drive the service over the WebSocket, from the state messages alone (``session`` None)."""

    @abstractmethod
    def message(self, session: SimulatedSession | None, state: dict[str, Any] | None) -> str | None:
        """This period's message (None: send nothing); ``state`` is the last state message received;
        ``session`` the simulated session (None: live, the operator knows what the states tell it)."""

    def path_index(self, comm_period_s: float) -> int | None:
        """The task path's sample (one per T_c of the operator's own clock) it sent last, for an operator that
        streams the path's poses; None for one that sends twists (its target stays with the object)."""
        return None


def _target_position(session: SimulatedSession | None, state: dict[str, Any] | None) -> Array:
    """The operator target's position (3,) [m]: exact on simulated time, the last state's when live."""
    if session is not None:
        return session.service.target.position
    assert state is not None
    return np.asarray(state["target"]["position"], dtype=np.float64)


class Task(ABC):
    """One row of the table; see the module."""

    name: str
    cell_name: str
    """The cell it runs in (``config/<cell_name>.yaml``)."""
    progress_window: int = 12
    """Path samples the object can pass in one step of the target at the speed caps (2 T_c), with a margin:
    how far ahead progress is looked for (less than any loop of the path, which may pass a pose twice)."""

    @property
    @abstractmethod
    def nominal_s(self) -> float:
        """How long the task takes at the operator's own speed [s]."""

    @abstractmethod
    def path(self, cell: CellConfig) -> Array:
        """(n, 4, 4) the object's intended poses along the task, in order (progress u = index / (n − 1))."""

    @abstractmethod
    def operator(self, cell: CellConfig) -> Operator:
        """A fresh operator for one run."""

    def describe_progress(self, u: float) -> str:
        """Progress ``u`` in [0, 1] in the task's own unit."""
        return f"{100.0 * u:.0f} %"


def _initial_pose(cell: CellConfig) -> Array:
    o = cell.object.initial_pose
    return pose_matrix(o.position, o.orientation)


# ---------------------------------------------------------------------- turns


class _ConstantTwist(Operator):
    def __init__(self, linear: Array, angular: Array) -> None:
        self._text = _twist(linear, angular)

    def message(self, session: SimulatedSession | None, state: dict[str, Any] | None) -> str | None:
        return self._text


@dataclass
class TurnTask(Task):
    """720° about a world axis through the cube's centre at ``TURN_RATE``."""

    name: str
    axis: tuple[float, float, float]
    cell_name: str = "inspection"
    rate_rad_s: float = TURN_RATE
    angle_rad: float = TURN_ANGLE

    @property
    def nominal_s(self) -> float:
        return self.angle_rad / self.rate_rad_s

    def path(self, cell: CellConfig) -> Array:
        T0 = _initial_pose(cell)
        p0, q0 = pose_to_position_quat(T0)
        n = math.ceil(self.angle_rad / SAMPLE_SPACING_RAD) + 1
        a = np.asarray(self.axis, dtype=np.float64)
        return np.stack(
            [pose_matrix(p0, quat_multiply(quat_exp(a * u * self.angle_rad), q0)) for u in np.linspace(0, 1, n)]
        )

    def operator(self, cell: CellConfig) -> Operator:
        return _ConstantTwist(np.zeros(3), self.rate_rad_s * np.asarray(self.axis, dtype=np.float64))

    def describe_progress(self, u: float) -> str:
        return f"{math.degrees(u * self.angle_rad):.0f}°"


# ---------------------------------------------------------------------- pipe orbits


def _pipe(cell: CellConfig) -> tuple[Array, Array]:
    """(centre (3,) [m], axis (3,)) of the cell's pipe."""
    pipe = next((o for o in cell.obstacles if o.name == "pipe"), None)
    if not isinstance(pipe, CylinderObstacle):
        raise ValueError(f"cell {cell.name!r} has no cylinder obstacle named 'pipe'")
    return np.asarray(pipe.pose.position, dtype=np.float64), quat_to_matrix(pipe.pose.orientation)[:, 2]


class _OrbitOperator(Operator):
    """v = ω × (p − c) from the target's position, pulled back onto the orbit's radius (as the pipe demo)."""

    def __init__(self, centre: Array, axis: Array, omega: Array, radius_m: float, turning: bool) -> None:
        self._c, self._a, self._w, self._r, self._turning = centre, axis, omega, radius_m, turning

    def message(self, session: SimulatedSession | None, state: dict[str, Any] | None) -> str | None:
        r = _target_position(session, state) - self._c
        r_perp = r - self._a * float(self._a @ r)
        dist = float(np.linalg.norm(r_perp))
        v = np.cross(self._w, r_perp)
        if dist > 1e-6:
            v = v + (self._r - dist) / dist * r_perp * 2.0  # [m/s], gain 2/s back onto the circle
        return _twist(v, self._w if self._turning else np.zeros(3))


@dataclass
class OrbitTask(Task):
    """``ORBIT_TURNS`` about the pipe's axis at ``ORBIT_RATE``; ``over_top``: the pipe demo's direction."""

    name: str
    over_top: bool
    turning: bool
    cell_name: str = "pipe"
    rate_rad_s: float = ORBIT_RATE
    turns: float = ORBIT_TURNS

    @property
    def nominal_s(self) -> float:
        return self.turns * 2.0 * math.pi / self.rate_rad_s

    def _omega(self, cell: CellConfig) -> Array:
        _c, axis = _pipe(cell)
        # the pipe demo: ω = −rate·a goes over the top first from the −y side
        return (-1.0 if self.over_top else 1.0) * self.rate_rad_s * axis

    def path(self, cell: CellConfig) -> Array:
        c, _axis = _pipe(cell)
        p0, q0 = pose_to_position_quat(_initial_pose(cell))
        w = self._omega(cell)
        total = self.turns * 2.0 * math.pi
        out = []
        for u in np.linspace(0.0, 1.0, math.ceil(total / SAMPLE_SPACING_RAD) + 1):
            R = quat_exp(w / self.rate_rad_s * u * total)
            p = c + quat_to_matrix(R) @ (p0 - c)
            out.append(pose_matrix(p, quat_multiply(R, q0) if self.turning else q0))
        return np.stack(out)

    def operator(self, cell: CellConfig) -> Operator:
        c, axis = _pipe(cell)
        p0 = np.asarray(cell.object.initial_pose.position, dtype=np.float64)
        radius = float(np.linalg.norm(np.cross(axis, p0 - c)))
        return _OrbitOperator(c, axis, self._omega(cell), radius, self.turning)

    def describe_progress(self, u: float) -> str:
        return f"{math.degrees(u * self.turns * 2.0 * math.pi):.0f}°"


# ---------------------------------------------------------------------- carry


class _WaypointOperator(Operator):
    """A twist toward the next waypoint from the target's position at ``speed``; the next once there."""

    live = False  # it steers on the target's exact position: a state 144 ms old would overshoot the waypoints

    def __init__(self, waypoints: Array, speed_m_s: float, period_s: float) -> None:
        self._w, self._v, self._dt, self._i = waypoints, speed_m_s, period_s, 1

    def message(self, session: SimulatedSession | None, state: dict[str, Any] | None) -> str | None:
        p = _target_position(session, state)
        while self._i < len(self._w) and float(np.linalg.norm(self._w[self._i] - p)) < 2e-4:
            self._i += 1
        if self._i >= len(self._w):
            return None
        d = self._w[self._i] - p
        dist = float(np.linalg.norm(d))
        return _twist(d / dist * min(self._v, dist / self._dt), np.zeros(3))


@dataclass
class CarryTask(Task):
    """The cube from the middle to R1's side, across to R2's side, back to the middle."""

    name: str = "carry"
    cell_name: str = "inspection"
    side_m: float = CARRY_SIDE_M
    speed_m_s: float = CARRY_SPEED

    def _waypoints(self, cell: CellConfig) -> Array:
        p0 = np.asarray(cell.object.initial_pose.position, dtype=np.float64)
        # the pair's bases, also when ``cell`` is one arm alone (task_runner.single_arm_cell)
        bases = [np.asarray(r.base.position, dtype=np.float64) for r in load_cell(self.cell_name).robots[:2]]
        across = bases[1] - bases[0]
        across[2] = 0.0
        u = across / np.linalg.norm(across)  # from R1's side to R2's
        return np.stack([p0, p0 - self.side_m * u, p0 + self.side_m * u, p0])

    @property
    def nominal_s(self) -> float:
        return 4.0 * self.side_m / self.speed_m_s

    def path(self, cell: CellConfig) -> Array:
        w = self._waypoints(cell)
        q0 = np.asarray(cell.object.initial_pose.orientation, dtype=np.float64)
        pts: list[Array] = []
        for a, b in itertools.pairwise(w):
            n = math.ceil(np.linalg.norm(b - a) / 0.001)
            pts.extend(a + (b - a) * s for s in np.linspace(0.0, 1.0, n, endpoint=False))
        pts.append(w[-1])
        return np.stack([pose_matrix(p, q0) for p in pts])

    def operator(self, cell: CellConfig) -> Operator:
        return _WaypointOperator(self._waypoints(cell), self.speed_m_s, cell.method.timing.comm_period_s)


# ---------------------------------------------------------------------- random 6-dof


class _PoseStreamOperator(Operator):
    """Poses of ``pose_at`` every T_c; the operator's clock advances at the last state's speed scale."""

    def __init__(self, task: RandomTask, cell: CellConfig) -> None:
        self._task, self._cell, self.s = task, cell, 0.0
        self._dt = cell.method.timing.comm_period_s

    def message(self, session: SimulatedSession | None, state: dict[str, Any] | None) -> str | None:
        if self.s >= self._task.nominal_s:
            return None
        scale = float(state.get("operator_speed_scale", 1.0)) if state is not None else 1.0
        self.s = min(self._task.nominal_s, self.s + self._dt * scale)
        return _pose(self._task.pose_at(self._cell, self.s))

    def path_index(self, comm_period_s: float) -> int | None:
        return int(self.s / comm_period_s + 1e-9)


@dataclass
class RandomTask(Task):
    """A seeded smooth 6-dof trajectory around the initial pose (see the module)."""

    name: str
    seed: int
    cell_name: str = "inspection"
    progress_window: int = 20
    duration_s: float = RANDOM_DURATION_S

    @property
    def nominal_s(self) -> float:
        return self.duration_s

    def _coefficients(self) -> tuple[Array, Array, Array]:
        """(amplitude (6, 2), angular frequency (6, 2) [rad/s], phase (6, 2) [rad])."""
        rng = np.random.default_rng(self.seed)
        limits = np.array([*RANDOM_AMPLITUDE_M, *RANDOM_AMPLITUDE_RAD])
        weights = rng.uniform(0.3, 1.0, (6, 2))
        # |sin(a) − sin(b)| ≤ 2: the two terms together stay within each coordinate's limit
        amplitude = limits[:, None] * weights / (2.0 * weights.sum(axis=1, keepdims=True))
        omega = 2.0 * math.pi * rng.uniform(*RANDOM_FREQUENCY_HZ, (6, 2))
        phase = rng.uniform(0.0, 2.0 * math.pi, (6, 2))
        return amplitude, omega, phase

    def pose_at(self, cell: CellConfig, t_s: float) -> Array:
        """The operator's pose (4, 4) at its own time ``t_s`` [s]; the initial pose at 0."""
        amplitude, omega, phase = self._coefficients()
        x = (amplitude * (np.sin(omega * t_s + phase) - np.sin(phase))).sum(axis=1)
        p0, q0 = pose_to_position_quat(_initial_pose(cell))
        return pose_matrix(p0 + x[:3], quat_multiply(quat_exp(x[3:]), q0))

    def path(self, cell: CellConfig) -> Array:
        dt = cell.method.timing.comm_period_s
        return np.stack([self.pose_at(cell, t) for t in np.arange(0.0, self.duration_s + 0.5 * dt, dt)])

    def operator(self, cell: CellConfig) -> Operator:
        return _PoseStreamOperator(self, cell)


TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        TurnTask("turn_+z", (0.0, 0.0, 1.0)),
        TurnTask("turn_-z", (0.0, 0.0, -1.0)),
        TurnTask("turn_+x", (1.0, 0.0, 0.0)),
        TurnTask("turn_-x", (-1.0, 0.0, 0.0)),
        TurnTask("turn_+y", (0.0, 1.0, 0.0)),
        TurnTask("turn_-y", (0.0, -1.0, 0.0)),
        OrbitTask("orbit_top_fixed", over_top=True, turning=False),
        OrbitTask("orbit_bottom_fixed", over_top=False, turning=False),
        OrbitTask("orbit_top_turning", over_top=True, turning=True),
        OrbitTask("orbit_bottom_turning", over_top=False, turning=True),
        CarryTask(),
        RandomTask("random_1", seed=1),
        RandomTask("random_2", seed=2),
        RandomTask("random_3", seed=3),
    )
}
"""Every task of the table, by name, in the table's order."""

__all__ = ["TASKS", "CarryTask", "Operator", "OrbitTask", "RandomTask", "Task", "TurnTask"]
