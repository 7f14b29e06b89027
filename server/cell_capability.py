"""What a cell can do: the feasibility oracle (:mod:`robots.feasibility`) on the cell's standard tasks.

For ``vrobot check-cell``: per task (the turns about ±x, ±y, ±z through the object's initial pose at
:data:`~server.simulation.tasks.TURN_RATE`; with a cylinder obstacle beside the object, the orbits around
it at :data:`~server.simulation.tasks.ORBIT_RATE`; with two arms or more, the carry at
:data:`~server.simulation.tasks.CARRY_SPEED`), how far chained handovers carry it (the pair, from the
cell's initial holder and grasp, with the cell's handover durations) and how far each arm alone does (on
its best grasp from the start, no handover). The geometry (IK, singularity guard, clearances) is sampled once
per task and shared by the pair's search and the single arms'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from config.schema import CellConfig, CylinderObstacle
from robots.feasibility import HandoverTiming, named_task, report_at, sample_task
from robots.feasibility.chain_search import chain_search, handover_samples
from robots.feasibility.feasibility_report import DEFAULT_STEP, TaskGeometry, tracks_at
from robots.feasibility.task_path import TaskPath
from robots.geometry.se3 import pose_matrix
from server.simulation.tasks import CARRY_SPEED, ORBIT_RATE, TURN_RATE

TURNS = ("turn+x", "turn-x", "turn+y", "turn-y", "turn+z", "turn-z")
ORBITS = ("orbit+", "orbit-", "orbit+turning", "orbit-turning")

QUICK_STEP = {"rad": math.radians(2.0), "m": 0.01}
"""``--quick`` sample spacing: 2° along turns and orbits (4× fewer samples than the oracle's default,
:data:`~robots.feasibility.feasibility_report.DEFAULT_STEP`), 10 mm along the carry (2×: at 20 mm the
inspection carry's chain was lost, 20 % instead of 71 %). A window's ends move by up to one spacing."""


@dataclass(frozen=True)
class TaskCapability:
    """The oracle's answer for one standard task."""

    task: str
    """The oracle's task name (``vrobot feasibility CELL TASK``)."""
    rate: float
    """The operator's rate [rad/s, or m/s for the carry]."""
    unit: str
    """``rad`` or ``m``: the unit of the limits."""
    length: float
    """The whole task [rad or m]."""
    pair: float | None
    """How far chained handovers carry it [rad or m]; None: the initial holder cannot hold it at the start."""
    complete: bool
    """The pair does the whole task."""
    handovers: int
    """Handovers in the pair's chain."""
    alone: dict[str, float | None]
    """robot id → how far it carries the task alone [rad or m] (None: no grasp holds at the start)."""


def beside_cylinder(cell: CellConfig) -> bool:
    """The cylinder obstacle nearest to the object's initial position (the one ``named_task``'s orbits go
    around) has the object beside it: the object's projection on its axis falls within its length. A pipe
    the object is to orbit does; the inspection cell's camera stand, 0.85 m off and below the object, does
    not (an "orbit" around it would be a 0.85 m circle no arm reaches)."""
    p0 = np.asarray(cell.object.initial_pose.position, dtype=np.float64)
    best: tuple[float, float, float] | None = None  # (distance to the axis, projection on it, half length)
    for o in cell.obstacles:
        if isinstance(o, CylinderObstacle):
            T = pose_matrix(o.pose.position, o.pose.orientation)
            d = p0 - T[:3, 3]
            along = float(d @ T[:3, 2])
            off = float(np.linalg.norm(d - along * T[:3, 2]))
            if best is None or off < best[0]:
                best = (off, along, 0.5 * o.length)
    return best is not None and abs(best[1]) <= best[2]


def standard_tasks(cell: CellConfig) -> list[tuple[str, TaskPath, float]]:
    """(name, task path, rate) of every standard task ``cell`` has (see the module doc)."""
    out: list[tuple[str, TaskPath, float]] = [(n, named_task(cell, n), TURN_RATE) for n in TURNS]
    if beside_cylinder(cell):
        out += [(n, named_task(cell, n), ORBIT_RATE) for n in ORBITS]
    if len(cell.robots) >= 2:
        out.append(("carry", named_task(cell, "carry"), CARRY_SPEED))
    return out


def _alone(geometry: TaskGeometry, rate: float, robot_id: str, timing: HandoverTiming) -> float | None:
    """How far ``robot_id`` carries the task alone: its farthest hold window from sample 0, any grasp."""
    tracks = tuple(t for t in tracks_at(geometry, rate) if t.robot_id == robot_id)
    cell = geometry.cell
    chain = chain_search(
        tracks,
        {robot_id: geometry.arms[robot_id]},
        face_of_grasp=geometry.face_of_grasp,
        n_samples=geometry.progress.size,
        phases=handover_samples(timing, rate=rate, step=geometry.step),
        initial_holder=robot_id,
        object_size=cell.object.size,
        safety_distance=cell.method.collision.safety_distance,
        handover_safety_distance=cell.method.collision.handover_safety_distance,
    )
    return float(geometry.progress[chain.reach]) if chain.reach >= 0 else None


def task_capability(cell: CellConfig, name: str, task: TaskPath, rate: float, *, quick: bool) -> TaskCapability:
    """The pair's and each arm's limit on one task (``quick``: :data:`QUICK_STEP` spacing)."""
    step = (QUICK_STEP if quick else DEFAULT_STEP)[task.progress_unit]
    geometry = sample_task(cell, task, step=step)
    timing = HandoverTiming.from_cell(cell)
    report = report_at(geometry, rate, timing)
    return TaskCapability(
        task=name,
        rate=rate,
        unit=task.progress_unit,
        length=task.length,
        pair=report.limit if report.chain.reach >= 0 else None,
        complete=report.chain.complete,
        handovers=max(len(report.chain.links) - 1, 0),
        alone={rid: _alone(geometry, rate, rid, timing) for rid in geometry.arms},
    )


def format_progress(x: float | None, unit: str, length: float) -> str:
    """A limit as the task table writes it: degrees for turns and orbits, a share of the path for the carry;
    ``-`` when nothing holds at the start."""
    if x is None:
        return "-"
    if unit == "rad":
        return f"{math.degrees(x):.1f} deg"
    return f"{100.0 * x / length:.0f} %"


__all__ = [
    "QUICK_STEP",
    "TaskCapability",
    "beside_cylinder",
    "format_progress",
    "standard_tasks",
    "task_capability",
]
