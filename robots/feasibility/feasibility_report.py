"""The oracle in one call: sample a task, every arm's windows on every grasp, the chain search at a rate.

:func:`feasibility` evaluates the geometry (IK, singularity guard, clearances: :class:`ArmWindowSampler`) once
per cell and task; the tracks and the chain depend on the rate and are cheap to redo, which
:func:`max_feasible_rate` uses to find the fastest rate at which the whole task is feasible.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.feasibility.arm_windows import ArmWindowSampler, GraspSamples
from robots.feasibility.branch_tracks import BranchTrack, branch_tracks, track_at_start
from robots.feasibility.chain_search import ChainResult, chain_search, handover_samples
from robots.feasibility.handover_timing import HandoverTiming
from robots.feasibility.task_path import TaskPath
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import grasp_faces, object_grasps

if TYPE_CHECKING:
    from robots.planning.initial_hold import InitialHold

Array = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)

DEFAULT_STEP = {"rad": math.radians(0.5), "m": 0.005, "s": 0.04}
"""Sample spacing by progress unit: 0.5° along turns and orbits, 5 mm along paths, 40 ms along timed paths."""


@dataclass(frozen=True)
class TaskGeometry:
    """Everything about a task that does not depend on the rate."""

    cell: CellConfig
    task: TaskPath
    progress: Array
    """(n,) progress of each sample [task unit]."""
    step: float
    """Spacing of the samples [task unit]."""
    samples: tuple[GraspSamples, ...]
    """One per arm and grasp."""
    arms: dict[str, ArmModel]
    face_of_grasp: tuple[int, ...]


@dataclass(frozen=True)
class FeasibilityReport:
    """The oracle's answer for one task at one rate."""

    geometry: TaskGeometry
    rate: float
    """The operator's constant rate [task unit / s]."""
    timing: HandoverTiming
    tracks: tuple[BranchTrack, ...]
    """Every hold window of every arm and grasp."""
    chain: ChainResult

    @property
    def limit(self) -> float:
        """How far the chain gets [task unit] (−inf when the initial holder cannot hold at the start)."""
        return float(self.geometry.progress[self.chain.reach]) if self.chain.reach >= 0 else -math.inf

    @property
    def progress(self) -> Array:
        return self.geometry.progress


def sample_task(
    cell: CellConfig, task: TaskPath, *, step: float | None = None, arms: dict[str, ArmModel] | None = None
) -> TaskGeometry:
    """Evaluate every arm on every grasp of ``object_grasps(cell.object)`` along ``task`` (``step`` [task
    unit], default :data:`DEFAULT_STEP`)."""
    arms = arms if arms is not None else {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    T_object_tool = object_grasps(cell.object)
    h = DEFAULT_STEP[task.progress_unit] if step is None else float(step)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"step must be positive, got {step}")
    period = task.period
    if period is not None:
        n_per = max(1, round(period / h))
        h = period / n_per
    n = math.floor(task.length / h + 1e-9) + 1
    progress = np.arange(n, dtype=np.float64) * h
    if period is not None and n > n_per:
        unique = np.arange(n_per)
        index = np.arange(n) % n_per
    else:
        unique, index = np.arange(n), np.arange(n)
    T_unique = task.poses(progress[unique])
    sampler = ArmWindowSampler(cell, arms, T_object_tool)
    samples = []
    for rid in arms:
        for g in range(T_object_tool.shape[0]):
            s = sampler.sample(rid, g, T_unique)
            samples.append(
                GraspSamples(
                    s.robot_id,
                    s.grasp,
                    s.q[index],
                    s.hold[index],
                    s.grasp_release[index],
                    s.detail[index],
                    s.sources,
                )
            )
    return TaskGeometry(cell, task, progress, h, tuple(samples), arms, tuple(grasp_faces(cell.object)))


def tracks_at(geometry: TaskGeometry, rate: float) -> tuple[BranchTrack, ...]:
    """Every hold window at ``rate`` [task unit / s]."""
    dt = geometry.step / rate
    out: list[BranchTrack] = []
    for s in geometry.samples:
        arm = geometry.arms[s.robot_id]
        out.extend(branch_tracks(s, dt_s=dt, v_max=np.asarray(arm.v_max)))
    return tuple(out)


def report_at(
    geometry: TaskGeometry,
    rate: float,
    timing: HandoverTiming | None = None,
    *,
    start: InitialHold | None = None,
) -> FeasibilityReport:
    """The windows and the chain at ``rate`` [task unit / s] (``timing``: default the cell's).

    The chain starts with the cell's initial holder on any grasp and IK branch at the task's start (on
    ``object.initial_grasp`` when the cell names one), or, with ``start``, only on its grasp and on the IK
    branch its joints are on: where the service starts (:func:`robots.planning.initial_hold.initial_hold`), for
    a limit to compare the service with."""
    if not (math.isfinite(rate) and rate > 0.0):
        raise ValueError(f"rate must be positive, got {rate}")
    cell = geometry.cell
    timing = HandoverTiming.from_cell(cell) if timing is None else timing
    tracks = tracks_at(geometry, rate)
    holder = cell.object.initial_holder or cell.robots[0].id
    entries = None
    if start is not None:  # only the track the service's first hold is on (none: an empty chain)
        k0 = track_at_start(tracks, start.robot_id, start.grasp, start.q)
        entries = {} if k0 < 0 else {k0: 0}
    chain = chain_search(
        tracks,
        geometry.arms,
        face_of_grasp=geometry.face_of_grasp,
        n_samples=geometry.progress.size,
        phases=handover_samples(timing, rate=rate, step=geometry.step),
        initial_holder=holder,
        initial_grasp=cell.object.initial_grasp,
        object_size=cell.object.size,
        safety_distance=cell.method.collision.safety_distance,
        handover_safety_distance=cell.method.collision.handover_safety_distance,
        initial_entries=entries,
    )
    return FeasibilityReport(geometry, rate, timing, tracks, chain)


def feasibility(
    cell: CellConfig,
    task: TaskPath,
    *,
    rate: float,
    step: float | None = None,
    timing: HandoverTiming | None = None,
) -> FeasibilityReport:
    """The oracle: ``task`` in ``cell`` at ``rate`` [task unit / s] (see the package doc)."""
    return report_at(sample_task(cell, task, step=step), rate, timing)


def max_feasible_rate(
    geometry: TaskGeometry,
    *,
    timing: HandoverTiming | None = None,
    low: float = 0.01,
    high: float = 2.0,
    tolerance: float = 0.005,
) -> float | None:
    """The fastest rate in [low, high] [task unit / s] at which the chain completes the whole task, to
    ``tolerance``; None when it does not complete even at ``low``.

    A bisection: it takes feasibility as monotonic in the rate (slower, the hold windows only lengthen and a
    handover spans less of the task), which holds but for a handover whose release would then fall earlier,
    outside the holder's release window; the rate returned is always one at which the chain completes."""
    if not report_at(geometry, low, timing).chain.complete:
        return None
    if report_at(geometry, high, timing).chain.complete:
        return high
    while high - low > tolerance:
        mid = 0.5 * (low + high)
        if report_at(geometry, mid, timing).chain.complete:
            low = mid
        else:
            high = mid
    return low
