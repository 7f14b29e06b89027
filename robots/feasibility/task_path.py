"""A task for the feasibility oracle: the object's world pose as a function of the task's progress.

A task is a small typed object (any :class:`TaskPath`): its ``progress_unit`` (``"rad"`` for turns and orbits,
``"m"`` for a carry along a path), its ``length`` in that unit, its ``period`` (the progress after which the
object's pose repeats, None when it never does) and ``poses(progress (n,)) -> T_world_object (n, 4, 4)``. The
task table (``benchmarks/bench_tasks.py``) can pass its own; :func:`named_task` builds the shipped ones.

- :class:`RotationTask`: a turn about a world axis through the object's initial position (orientation
  ``R(axis, s)·R_0``).
- :class:`OrbitTask`: the object's centre circles an axis (e.g. the pipe's) at its initial distance; its
  orientation stays fixed (``turning=False``) or turns with the orbit (a rigid rotation about that axis).
- :class:`PathTask`: straight segments between waypoints, progress = arc length of the object's centre [m],
  orientation interpolated per segment (SLERP).
- :class:`TimedPathTask`: any trajectory given as a pose per time (e.g. the task table's seeded random 6-dof
  operators), progress = the operator's own time [s]; its rate is 1 (s/s) at the operator's own speed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig, CylinderObstacle
from robots.errors import InvalidInputError
from robots.geometry.se3 import pose_matrix, quat_conjugate, quat_exp, quat_log, quat_multiply, quat_normalize

Array = npt.NDArray[np.float64]

ProgressUnit = Literal["rad", "m", "s"]

TAU = 2.0 * math.pi


class TaskPath(Protocol):
    """What the oracle needs of a task."""

    @property
    def name(self) -> str:
        """Short label for tables and plots."""
        ...

    @property
    def progress_unit(self) -> ProgressUnit:
        """Unit of the progress: ``"rad"`` (turns, orbits) or ``"m"`` (paths)."""
        ...

    @property
    def length(self) -> float:
        """Progress at the end of the task, in ``progress_unit``."""
        ...

    @property
    def period(self) -> float | None:
        """Progress after which the object's pose repeats (None: it does not)."""
        ...

    def poses(self, progress: npt.ArrayLike) -> Array:
        """``T_world_object`` (n, 4, 4) at progress (n,) in [0, length]."""
        ...


def _unit_axis(axis: npt.ArrayLike, what: str) -> Array:
    a = np.asarray(axis, dtype=np.float64).reshape(-1)
    n = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
    if not np.isfinite(n) or n < 1e-12:
        raise InvalidInputError(what, f"must be a non-zero 3-vector, got {axis!r}")
    return a / n


def _rotations_about(axis: Array, angles: Array) -> Array:
    """(n, 3, 3) rotation matrices of ``angles`` (n,) [rad] about the unit ``axis`` (3,) (Rodrigues)."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s = np.sin(angles)[:, None, None]
    c = np.cos(angles)[:, None, None]
    return np.eye(3)[None] + s * K[None] + (1.0 - c) * (K @ K)[None]


def _checked_progress(progress: npt.ArrayLike, length: float) -> Array:
    s = np.asarray(progress, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(s)) or (s.size and (s.min() < -1e-9 or s.max() > length + 1e-9)):
        raise InvalidInputError("progress", f"must be finite and within [0, {length}]")
    return s


@dataclass(frozen=True)
class RotationTask:
    """Turn the object by ``length`` [rad] about ``axis_world`` through its initial position."""

    name: str
    T_world_start: Array
    """(4, 4) the object's pose at progress 0."""
    axis_world: Array
    """(3,) unit axis in the world frame; the turn is right-handed about it."""
    length: float
    """Total angle [rad] (> 0)."""
    progress_unit: ProgressUnit = field(default="rad", init=False)

    @property
    def period(self) -> float | None:
        return TAU

    def poses(self, progress: npt.ArrayLike) -> Array:
        s = _checked_progress(progress, self.length)
        T = np.repeat(np.asarray(self.T_world_start, dtype=np.float64)[None], s.size, axis=0)
        T[:, :3, :3] = _rotations_about(_unit_axis(self.axis_world, "axis_world"), s) @ T[:, :3, :3]
        return T


@dataclass(frozen=True)
class OrbitTask:
    """Move the object's centre ``length`` [rad] around the axis through ``centre_world`` along ``axis_world``."""

    name: str
    T_world_start: Array
    """(4, 4) the object's pose at progress 0 (its distance to the axis is the orbit's radius)."""
    centre_world: Array
    """(3,) a point on the orbit's axis [m]."""
    axis_world: Array
    """(3,) unit axis; the orbit is right-handed about it."""
    length: float
    """Total orbit angle [rad] (> 0)."""
    turning: bool = False
    """The object turns with the orbit (a rigid rotation about the axis); False: its orientation is fixed."""
    progress_unit: ProgressUnit = field(default="rad", init=False)

    @property
    def period(self) -> float | None:
        return TAU

    def poses(self, progress: npt.ArrayLike) -> Array:
        s = _checked_progress(progress, self.length)
        R = _rotations_about(_unit_axis(self.axis_world, "axis_world"), s)
        T0 = np.asarray(self.T_world_start, dtype=np.float64)
        c = np.asarray(self.centre_world, dtype=np.float64)
        T = np.repeat(T0[None], s.size, axis=0)
        T[:, :3, 3] = c + R @ (T0[:3, 3] - c)  # p(s) = c + R(s)·(p_0 − c)
        if self.turning:
            T[:, :3, :3] = R @ T0[:3, :3]
        return T


@dataclass(frozen=True)
class PathTask:
    """Carry the object along straight segments between waypoints; progress is the arc length [m]."""

    name: str
    positions_world: Array
    """(m, 3) waypoints of the object's centre [m], m ≥ 2, consecutive ones distinct."""
    orientations_wxyz: Array
    """(m, 4) the object's orientation at each waypoint (wxyz), SLERP between them."""
    progress_unit: ProgressUnit = field(default="m", init=False)

    def __post_init__(self) -> None:
        P = np.asarray(self.positions_world, dtype=np.float64)
        Q = np.asarray(self.orientations_wxyz, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2 or Q.shape != (P.shape[0], 4):
            raise InvalidInputError("positions_world", "need (m ≥ 2, 3) waypoints and (m, 4) quaternions")
        if not (np.all(np.isfinite(P)) and np.all(np.isfinite(Q))):
            raise InvalidInputError("positions_world", "waypoints must be finite")
        if np.any(np.linalg.norm(np.diff(P, axis=0), axis=1) < 1e-9):
            raise InvalidInputError("positions_world", "consecutive waypoints must differ")

    @property
    def period(self) -> float | None:
        return None

    @property
    def _cumulative(self) -> Array:
        seg = np.linalg.norm(np.diff(np.asarray(self.positions_world, dtype=np.float64), axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def length(self) -> float:
        return float(self._cumulative[-1])

    def poses(self, progress: npt.ArrayLike) -> Array:
        cum = self._cumulative
        s = _checked_progress(progress, float(cum[-1]))
        P = np.asarray(self.positions_world, dtype=np.float64)
        Qw = quat_normalize(np.asarray(self.orientations_wxyz, dtype=np.float64))
        k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(cum) - 2)
        u = np.clip((s - cum[k]) / (cum[k + 1] - cum[k]), 0.0, 1.0)
        pos = P[k] + u[:, None] * (P[k + 1] - P[k])
        # SLERP: q(u) = q_k · exp(u · log(q_k* · q_{k+1}))
        rel = quat_multiply(quat_conjugate(Qw[k]), Qw[k + 1])
        rel = np.where(rel[:, :1] < 0.0, -rel, rel)  # the short way round
        quat = quat_multiply(Qw[k], quat_exp(u[:, None] * quat_log(rel)))
        return np.stack([pose_matrix(p, q) for p, q in zip(pos, quat, strict=True)])


@dataclass(frozen=True)
class TimedPathTask:
    """A trajectory given by its pose at each time of the operator's own clock; progress is that time [s]."""

    name: str
    duration_s: float
    pose_at: Callable[[float], Array]
    """``T_world_object`` (4, 4) at the operator's time [s], for any time in [0, ``duration_s``]."""
    progress_unit: ProgressUnit = field(default="s", init=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration_s) and self.duration_s > 0.0):
            raise InvalidInputError("duration_s", f"must be positive, got {self.duration_s!r}")

    @property
    def period(self) -> float | None:
        return None

    @property
    def length(self) -> float:
        return float(self.duration_s)

    def poses(self, progress: npt.ArrayLike) -> Array:
        s = _checked_progress(progress, self.duration_s)
        return np.stack([np.asarray(self.pose_at(float(t)), dtype=np.float64) for t in s])


def _initial_pose(cell: CellConfig) -> Array:
    p = cell.object.initial_pose
    return pose_matrix(p.position, p.orientation)


_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}

TASK_NAMES = (
    "turn+x", "turn-x", "turn+y", "turn-y", "turn+z", "turn-z",
    "orbit+", "orbit-", "orbit+turning", "orbit-turning", "carry",
)  # fmt: skip
"""The names :func:`named_task` knows."""


def named_task(cell: CellConfig, name: str, *, length: float | None = None) -> TaskPath:
    """A shipped task of ``cell`` by name (:data:`TASK_NAMES`).

    - ``turn±x|y|z``: a turn about that world axis through the object's initial position, 720° by default;
    - ``orbit±`` / ``orbit±turning``: an orbit (right-handed about the axis for +) around the cylinder obstacle
      nearest to the object (the pipe), the object's orientation fixed or turning with it, 720° by default;
    - ``carry``: from the initial position 0.2 m toward the first arm's side, across to 0.2 m on the last
      arm's side and back (horizontal, along the line between the two bases), orientation fixed, 0.8 m.

    ``length``: overrides the total angle [rad] of a turn or orbit. Raises InvalidInputError for an unknown
    name, an orbit in a cell without a cylinder obstacle, or a carry with fewer than two arms.
    """
    T0 = _initial_pose(cell)
    total = 4.0 * math.pi if length is None else float(length)
    if not (math.isfinite(total) and total > 0.0):
        raise InvalidInputError("length", f"must be positive [rad], got {length}")
    if name.startswith("turn") and len(name) == 6 and name[4] in "+-" and name[5] in _AXES:
        sign = 1.0 if name[4] == "+" else -1.0
        return RotationTask(name, T0, sign * _AXES[name[5]], total)
    if name in ("orbit+", "orbit-", "orbit+turning", "orbit-turning"):
        cylinders = [o for o in cell.obstacles if isinstance(o, CylinderObstacle)]
        if not cylinders:
            raise InvalidInputError("task", f"{name}: cell {cell.name!r} has no cylinder obstacle to orbit")
        p0 = T0[:3, 3]

        def axis_distance(o: CylinderObstacle) -> float:
            T = pose_matrix(o.pose.position, o.pose.orientation)
            d = p0 - T[:3, 3]
            return float(np.linalg.norm(d - (d @ T[:3, 2]) * T[:3, 2]))

        pipe = min(cylinders, key=axis_distance)
        T_pipe = pose_matrix(pipe.pose.position, pipe.pose.orientation)
        a = T_pipe[:3, 2]
        c = T_pipe[:3, 3] + ((p0 - T_pipe[:3, 3]) @ a) * a  # the axis point in the object's orbit plane
        sign = 1.0 if name[5] == "+" else -1.0
        return OrbitTask(name, T0, c, sign * a, total, turning=name.endswith("turning"))
    if name == "carry":
        if len(cell.robots) < 2:
            raise InvalidInputError("task", "carry needs two arms (it goes from one arm's side to the other's)")
        d = np.asarray(cell.robots[-1].base.position, float) - np.asarray(cell.robots[0].base.position, float)
        d[2] = 0.0
        u = _unit_axis(d, "arm bases")
        p0 = T0[:3, 3]
        P = np.stack([p0, p0 - 0.2 * u, p0 + 0.2 * u, p0])
        q0 = np.asarray(cell.object.initial_pose.orientation, dtype=np.float64)
        return PathTask(name, P, np.repeat(q0[None], 4, axis=0))
    raise InvalidInputError("task", f"unknown task {name!r}; known: {', '.join(TASK_NAMES)}")
