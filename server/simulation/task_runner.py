"""One task of the table on simulated time: the operator never paced, every guarantee checked every tick.

:func:`run_task` builds a :class:`SimulatedSession` of the task's cell (the pair, or one arm alone:
:func:`single_arm_cell`), lets the task's operator send its message every T_c, steps the service, feeds the
:class:`~server.simulation.guarantee_checker.GuaranteeChecker`, and measures the object's progress along the
task's path (:class:`PathProgress`), the holds, the transfers and each handover's phases. A run ends when the
object has done the task, when it has made no progress for ``stuck_s``, or after ``seconds``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from config.loader import load_cell
from config.schema import CellConfig
from robots.geometry.se3 import pose_error
from robots.kinematics.arm_model import ArmModel
from robots.planning.cell_controller import ControllerError
from robots.planning.planning_budget import CountingClock, use_planning_clock
from server.simulation.guarantee_checker import GuaranteeChecker
from server.simulation.simulated_session import SimulatedSession
from server.simulation.tasks import Task

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

PROGRESS_TOL_M = 0.002
"""The object has reached a pose of the path when within this distance [m] ..."""
PROGRESS_TOL_RAD = 0.02
"""... and this rotation of it [rad]."""
STUCK_S = 12.0
"""A run whose object has made no progress for this long ends [s]."""
TIME_LIMIT_FACTOR = 2.0
"""A run ends after this many times the task's nominal duration (plus ``TIME_LIMIT_EXTRA_S``)."""
TIME_LIMIT_EXTRA_S = 5.0
PHASES = ("approach", "grasp", "release", "retreat")


def single_arm_cell(cell: CellConfig, robot_id: str) -> CellConfig:
    """``cell`` with only ``robot_id`` (holding the object at the start, on any grasp it reaches)."""
    robots = [r for r in cell.robots if r.id == robot_id]
    if not robots:
        raise ValueError(f"cell {cell.name!r} has no robot {robot_id!r}")
    obj = cell.object.model_copy(update={"initial_holder": robot_id, "initial_grasp": None})
    return CellConfig.model_validate(
        {**cell.model_dump(), "robots": [robots[0].model_dump()], "object": obj.model_dump()}
    )


class PathProgress:
    """How far along a sampled path (n, 4, 4) the object has come: the farthest sample, within ``window``
    samples ahead of the last one reached, that it has been within the tolerances of."""

    def __init__(self, path: Array, *, window: int) -> None:
        self._path = np.asarray(path, dtype=np.float64)
        self._window = window
        self.index = 0

    @property
    def u(self) -> float:
        """Progress in [0, 1]."""
        return self.index / max(1, len(self._path) - 1)

    def update(self, T_world_object: Array, *, operator_index: int | None = None) -> bool:
        """Take the object's pose now (4, 4); True when it advanced.

        ``operator_index``: the path sample the operator has sent last, when it streams the path's poses
        itself. After a hold such an operator is ahead: the target goes straight to its latest pose (the
        saturated pose stream, issue 11 item 6), and the object rejoins the path there, past the window; the
        search then reaches up to the operator's sample (never past what it has sent)."""
        stop = self.index + self._window + 1
        if operator_index is not None:
            stop = max(stop, operator_index + 1)
        window = self._path[self.index : stop]
        dp, dr = pose_error(window, T_world_object)
        near = np.flatnonzero((np.asarray(dp) <= PROGRESS_TOL_M) & (np.asarray(dr) <= PROGRESS_TOL_RAD))
        if near.size and int(near[-1]) > 0:
            self.index += int(near[-1])
            return True
        return False


@dataclass
class TaskResult:
    """One run of one task (see :func:`run_task`)."""

    task: str
    arms: str
    """``pair`` or ``<id> alone``."""
    progress: float
    """Fraction of the task's path the object went along, in [0, 1]."""
    progress_text: str
    done: bool
    end: str
    """Why the run ended: ``done``, ``stuck <s> s: <hold reason>``, ``time limit``."""
    sim_s: float
    """Simulated time of the run [s]."""
    nominal_s: float
    slowdown: float | None
    """Time taken for the progress made over its time at the operator's own speed (1: not slowed)."""
    holds: int
    """Times the Virtual Robot went from following to holding the object still."""
    held_s: float
    transfers: int
    """Completed handovers (the active arm changed)."""
    aborted_transfers: int
    min_scale: float
    """Smallest operator_speed_scale the state showed."""
    refusals: dict[str, int] = field(default_factory=dict)
    """Operator messages refused, by error code."""
    phases: dict[str, list[float]] = field(default_factory=dict)
    """Durations of each phase of the completed handovers, and ``handover`` (approach start → released) [s]."""
    violations: int = 0
    violation_summary: str = "0"
    first_violations: list[str] = field(default_factory=list)
    min_clearance_mm: float = math.inf
    min_arm_arm_mm: float = math.inf
    min_handover_mm: float = math.inf
    wall_s: float = 0.0
    last_hold_reason: str | None = None

    def as_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        for k in ("min_clearance_mm", "min_arm_arm_mm", "min_handover_mm"):
            d[k] = None if not math.isfinite(d[k]) else d[k]
        return d


class _HandoverClock:
    """Phase durations of each handover from the per-tick transfer state, and each one's **floor**: what it
    costs at the joint speed limits and the grippers' stroke times with nothing in the way,
    ``max_j |q_grasp − q_start|_j / v_max,j + close_time + T_c + open_time`` (the incoming arm's joints when
    the approach started and when its jaws started closing; one command period with both holding)."""

    def __init__(self, *, v_max: Mapping[str, Array], close_s: float, open_s: float, comm_period_s: float) -> None:
        self.phases: dict[str, list[float]] = {p: [] for p in (*PHASES, "handover", "floor")}
        self._v_max = {rid: np.asarray(v, dtype=np.float64) for rid, v in v_max.items()}
        self._fixed_s = close_s + comm_period_s + open_s
        self._q_start: Array | None = None
        self._floor: float | None = None
        self.aborted = 0
        self._phase = "none"
        self._since = 0.0
        self._current: dict[str, float] = {}
        self._approach_start: float | None = None
        self._released: float | None = None
        self._was_aborted = False

    def tick(self, t: float, transfer: Any, commands: Mapping[str, Array] | None = None) -> None:
        phase = str(getattr(transfer, "phase", "none"))
        to_id = str(getattr(transfer, "to_id", None))
        self._was_aborted = self._was_aborted or bool(getattr(transfer, "aborted", False))
        if phase == self._phase:
            return
        if self._phase in PHASES:
            self._current[self._phase] = t - self._since
        if phase == "approach":
            self._approach_start = t
            if commands is not None and to_id in commands:
                self._q_start = np.asarray(commands[to_id], dtype=np.float64)
        if phase == "grasp" and self._q_start is not None and commands is not None and to_id in commands:
            move = np.abs(np.asarray(commands[to_id], dtype=np.float64) - self._q_start) / self._v_max[to_id]
            self._floor = float(np.max(move)) + self._fixed_s
        if self._phase == "release" and phase == "retreat":
            self._released = t
        if phase == "none":
            if not self._was_aborted and self._released is not None and self._approach_start is not None:
                for p, d in self._current.items():
                    self.phases[p].append(d)
                self.phases["handover"].append(self._released - self._approach_start)
                if self._floor is not None:
                    self.phases["floor"].append(self._floor)
            elif self._was_aborted:
                self.aborted += 1
            self._current, self._approach_start, self._released, self._was_aborted = {}, None, None, False
            self._q_start, self._floor = None, None
        self._phase, self._since = phase, t


def run_task(
    task: Task,
    *,
    arm: str | None = None,
    seconds: float | None = None,
    stuck_s: float = STUCK_S,
    method_overrides: Mapping[str, Any] | None = None,
    seed: int = 0,
    robot_overrides: Mapping[str, Any] | None = None,
) -> TaskResult:
    """Run ``task`` with the pair (``arm`` None) or with ``arm`` alone; ``seconds``: the time limit [s]
    (default ``TIME_LIMIT_FACTOR`` × nominal + ``TIME_LIMIT_EXTRA_S``); ``robot_overrides``: fields set on every
    robot of the cell (``{"acceleration_limits": False}``).

    The planners' budgets are counted in iterations (a :class:`CountingClock`, as ``vrobot replay`` does), not
    in host seconds: a run is the same on a loaded host as on an idle one."""
    use_planning_clock(CountingClock())
    try:
        return _run_task(
            task,
            arm=arm,
            seconds=seconds,
            stuck_s=stuck_s,
            method_overrides=method_overrides,
            seed=seed,
            robot_overrides=robot_overrides,
        )
    finally:
        use_planning_clock(None)


def _run_task(
    task: Task,
    *,
    arm: str | None = None,
    seconds: float | None = None,
    stuck_s: float = STUCK_S,
    method_overrides: Mapping[str, Any] | None = None,
    seed: int = 0,
    robot_overrides: Mapping[str, Any] | None = None,
) -> TaskResult:
    wall0 = time.perf_counter()
    cell = load_cell(task.cell_name)
    if robot_overrides:
        cell = cell.model_copy(
            update={"robots": [r.model_copy(update=dict(robot_overrides)) for r in cell.robots]}
        )
    if arm is not None:
        cell = single_arm_cell(cell, arm)
    limit_s = TIME_LIMIT_FACTOR * task.nominal_s + TIME_LIMIT_EXTRA_S if seconds is None else seconds
    progress = PathProgress(task.path(cell), window=task.progress_window)
    handovers = _HandoverClock(
        v_max={r.id: ArmModel(r, cell.gripper).v_max for r in cell.robots},
        close_s=cell.gripper.close_time_s,
        open_s=cell.gripper.open_time_s,
        comm_period_s=cell.method.timing.comm_period_s,
    )
    refusals: dict[str, int] = {}
    holds = transfers = 0
    held_s = 0.0
    min_scale = 1.0
    was_held = False
    last_reason: str | None = None
    t_progress = 0.0
    end = "time limit"
    try:
        session = SimulatedSession(cell, method_overrides=method_overrides, seed=seed)
    except ControllerError as e:  # e.g. one arm alone that cannot hold the object where the task starts
        return TaskResult(
            task=task.name,
            arms="pair" if arm is None else f"{arm} alone",
            progress=0.0,
            progress_text=f"{task.describe_progress(0.0)} (start)",
            done=False,
            end=f"cannot start: {e}",
            sim_s=0.0,
            nominal_s=task.nominal_s,
            slowdown=None,
            holds=0,
            held_s=0.0,
            transfers=0,
            aborted_transfers=0,
            min_scale=1.0,
            wall_s=time.perf_counter() - wall0,
        )
    with session:
        svc = session.service
        checker = GuaranteeChecker(session)
        operator = task.operator(cell)
        first = session.state()
        state: dict[str, Any] | None = first
        active = first["active"]
        dt = session.comm_period_s
        for _ in range(math.ceil(limit_s / dt)):
            text = operator.message(session, state)
            if text is not None:
                for reply in session.send(text):
                    refusals[reply["code"]] = refusals.get(reply["code"], 0) + 1
            s = session.step()
            if s is not None:
                state = s
                min_scale = min(min_scale, float(s.get("operator_speed_scale", 1.0)))
            checker.observe()
            t = session.now_s
            out = svc.last_output
            held = svc.held or bool(getattr(out, "held", False))
            if held:
                held_s += dt
                last_reason = svc.hold_reason or getattr(out, "hold_reason", None)
            holds += int(held and not was_held)
            was_held = held
            now_active = getattr(out, "active_id", active)
            transfers += int(now_active != active)
            active = now_active
            handovers.tick(t, getattr(out, "transfer", None), getattr(out, "commands", None))
            if progress.update(svc.T_world_object, operator_index=operator.path_index(dt)):
                t_progress = t
            if progress.u >= 1.0:
                end = "done"
                break
            if t - t_progress > stuck_s:
                end = f"stuck {stuck_s:.0f} s: {last_reason or 'the object does not follow'}"
                break
        sim_s = session.now_s
    u = progress.u
    slowdown = t_progress / (u * task.nominal_s) if u > 0.0 else None
    rep = checker.report
    return TaskResult(
        task=task.name,
        arms="pair" if arm is None else f"{arm} alone",
        progress=u,
        progress_text=task.describe_progress(u),
        done=end == "done",
        end=end,
        sim_s=sim_s,
        nominal_s=task.nominal_s,
        slowdown=slowdown,
        holds=holds,
        held_s=held_s,
        transfers=transfers,
        aborted_transfers=handovers.aborted,
        min_scale=min_scale,
        refusals=refusals,
        phases=handovers.phases,
        violations=rep.total,
        violation_summary=rep.summary(),
        first_violations=[f"{v.time_s:.2f} s {v.kind} {v.robot_id}: {v.detail}" for v in rep.violations[:5]],
        min_clearance_mm=1000.0 * rep.min_clearance_m,
        min_arm_arm_mm=1000.0 * rep.min_arm_arm_m,
        min_handover_mm=1000.0 * rep.min_handover_m,
        wall_s=time.perf_counter() - wall0,
        last_hold_reason=last_reason,
    )


__all__ = ["PathProgress", "TaskResult", "run_task", "single_arm_cell"]
