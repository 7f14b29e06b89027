"""One full selection cycle (§III–IV, ``Evaluator.evaluate``) on the inspection cell: median and p99.

Issue #3: 2 arms, 6 grasps each (8 since the inspection cell also offers ±x at 90°), k = 5,
N = M = 16; goal p99 ≤ 5 ms on this machine (the paper's budget is T_s = 144 ms). In the same run: the plain
per-sample loop of the same equations
(``tests/reference/evaluator_reference.py``) and the floor, bare pinocchio ``forwardKinematics`` +
``computeFrameJacobian`` for as many configurations as the cycle solves (every IK target of every
candidate); both ratios. Then how the cost grows with robots (1–4, a synthetic cell), grasps (1–6), k (1–10)
and N = M (4–32).

Two cases of the main cell: "holding" (R1 holds the cube: 1 candidate for R1 + 5 free grasps for R2, the
steady state) and "all grasps" (nobody holds: every robot on all its grasps, 2 × 12 candidates, the worst case).
The operator's trajectory moves every cycle (a slow circle and a turn about z), so nothing is cached by
accident. The machine is shared: the load average is printed with the numbers.

Each cycle is timed twice: wall clock (``time.perf_counter``) and the calling thread's CPU time
(``time.thread_time``: a cycle the hypervisor or another process deschedules does not count its wait). Issue
#3's goal is judged on the CPU-time p99, shown next to the wall-clock p99 and the "host probe": a fixed numpy
workload as long as the median cycle, timed the same two ways, i.e. what the host's stalls alone do to a p99.

Run: ``python -m benchmarks.bench_selection_cycle`` (``--quick`` for fewer cycles, ``--cycles=300`` for that
many cycles of the two main cases). ``--sections`` prints instead where one cycle's time goes: the median
per cycle of each section's inclusive wall time (perf_counter wrappers around the evaluator's steps and the
functions they call, ~1 µs each, not cProfile), for both main cases.
"""

from __future__ import annotations

import functools
import importlib
import os
import statistics
import sys
import time
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

import robots.selection.candidate_ik as candidate_ik_module
from config.loader import load_cell
from config.schema import CellConfig, Pose, RobotConfig
from robots.collision.collision_scene import CollisionScene
from robots.compiled import warm_up
from robots.geometry.se3 import pose_matrix, quat_exp
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import n_grasps, same_face_grasps
from robots.kinematics.ik_solution import OpwSolutions
from robots.selection.evaluator import Evaluator
from robots.selection.selection_result import EvaluationInput, OperatorTrajectory, RobotInput
from tests.reference.evaluator_reference import evaluate_reference

Array = npt.NDArray[np.float64]

HISTORY = 12
"""Operator samples handed to each cycle."""


def _extra_robots(cell: CellConfig, n: int) -> CellConfig:
    """A synthetic cell with n arms: the inspection pair plus arms on −x and +x facing the cube."""
    extra = [
        RobotConfig(id="R3", base=Pose(position=(-0.6, 0.0, 0.0)), home_q=(0.0, 0.3, 1.2, 0.0, 1.2, 0.0)),
        RobotConfig(
            id="R4",
            base=Pose(position=(0.45, -0.45, 0.0), orientation=(0.38268343, 0.0, 0.0, 0.92387953)),
            home_q=(0.0, 0.3, 1.2, 0.0, 1.2, 0.0),
        ),
    ]
    robots = [*cell.robots, *extra][:n]
    return cell.model_copy(update={"robots": robots})


class CycleRig:
    """An evaluator on a cell and a moving operator, producing one EvaluationInput per cycle."""

    def __init__(self, cell: CellConfig, *, holding: bool, n_grasps: int = 6) -> None:
        """``n_grasps``: the cube faces left free (0..5 first), each at every jaw angle of the cell."""
        self.cell = cell
        self.arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
        self.ev = Evaluator(cell, self.arms, CollisionScene(cell))
        self.holding = holding
        self.n_grasps = n_grasps
        self.T_s = cell.method.timing.selection_period_s
        self.p0 = np.array(cell.object.initial_pose.position)
        self.holder = cell.object.initial_holder or cell.robots[0].id
        self.q_home = {r.id: np.array(r.home_q, dtype=np.float64) for r in cell.robots}
        T0 = self._pose(0.0)
        arm = self.arms[self.holder]
        for g in range(self.ev.T_tool_object.shape[0]):
            s = arm.ik(T0, self.ev.T_tool_object[g], self.q_home[self.holder])
            if s.reachable[0]:
                self.grasp, self.q_hold = g, s.q[0]
                break
        else:
            raise RuntimeError("the holder cannot reach the object")

    def _position(self, t: Array) -> Array:
        w = 2.0 * np.pi / 8.0  # an 8 s circle of 1.5 cm radius in the y–z plane
        return self.p0 + 0.015 * np.stack([0.0 * t, np.sin(w * t), np.cos(w * t) - 1.0], axis=-1)

    def _quat(self, t: Array) -> Array:
        return quat_exp(np.stack([0.0 * t, 0.0 * t, 0.05 * t], axis=-1))  # 0.05 rad/s about z

    def _pose(self, t: float) -> Array:
        ta = np.array([t])
        return pose_matrix(self._position(ta)[0], self._quat(ta)[0])

    def input(self, cycle: int) -> EvaluationInput:
        t = (cycle + np.arange(HISTORY, dtype=np.float64)) * self.T_s
        traj = OperatorTrajectory(t, self._position(t), self._quat(t))
        T_now = pose_matrix(traj.positions[-1], traj.orientations_wxyz[-1])
        busy = frozenset(range(self.n_grasps, 6))
        if self.holding:
            s = self.arms[self.holder].ik(T_now, self.ev.T_tool_object[self.grasp], self.q_hold)
            if s.reachable[0]:
                self.q_hold = s.q[0]
            busy = busy | {self.grasp}
        robots = tuple(
            RobotInput(rid, self.q_hold, True, self.grasp)
            if self.holding and rid == self.holder
            else RobotInput(rid, self.q_home[rid], False, None)
            for rid in self.arms
        )
        return EvaluationInput(
            time_s=float(t[-1]),
            robots=robots,
            trajectory=traj,
            active_id=self.holder if self.holding else None,
            T_world_object=T_now,
            busy_grasps=busy,
        )

    def configurations_per_cycle(self, inp: EvaluationInput) -> int:
        """Configurations one cycle solves (IK, then FK + Jacobian), counted on a real cycle: every
        candidate now, at the k means and the pre-grasp; those that reach the object now also at the k·N
        target samples (and (k−1)·M sources when M ≠ N)."""
        counted = [0]
        original = candidate_ik_module.ik_arms_indexed_all

        def counting(
            arms: Sequence[ArmModel],
            T_world_object: Sequence[Array],
            object_index: Sequence[npt.NDArray[np.int64]],
            T_tool_object: Sequence[Array],
            grasp_index: Sequence[npt.NDArray[np.int64]],
        ) -> list[OpwSolutions]:
            counted[0] += sum(int(np.shape(idx)[0]) for idx in object_index)
            return original(arms, T_world_object, object_index, T_tool_object, grasp_index)

        candidate_ik_module.ik_arms_indexed_all = counting
        try:
            self.ev.evaluate(inp)
        finally:
            candidate_ik_module.ik_arms_indexed_all = original
        return counted[0]


def time_cycles(rig: CycleRig, cycles: int, *, warmup: int = 5) -> tuple[list[float], list[float]]:
    """(wall time [s], calling thread's CPU time [s]) of ``Evaluator.evaluate`` for each of ``cycles``
    consecutive cycles."""
    for c in range(warmup):
        rig.ev.evaluate(rig.input(c))
    wall, cpu = [], []
    for c in range(warmup, warmup + cycles):
        inp = rig.input(c)
        c0, t0 = time.thread_time(), time.perf_counter()
        rig.ev.evaluate(inp)
        t1, c1 = time.perf_counter(), time.thread_time()
        wall.append(t1 - t0)
        cpu.append(c1 - c0)
    return wall, cpu


def floor_time(rig: CycleRig, n_configs: int, repeats: int = 5) -> float:
    """Median time [s] of bare pinocchio FK + frame Jacobian over ``n_configs`` configurations."""
    arm = next(iter(rig.arms.values()))
    model = arm.model
    data = model.createData()
    fid = model.getFrameId("tool")
    rng = np.random.default_rng(0)
    Q = rng.uniform(arm.q_lower, arm.q_upper, size=(n_configs, 6))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for q in Q:
            pin.forwardKinematics(model, data, q)
            pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def host_probe(cycles: int, target_s: float) -> tuple[list[float], list[float]]:
    """(wall time [s], thread CPU time [s]) of each of ``cycles`` runs of a fixed numpy workload about
    ``target_s`` long, timed like the cycle: what the shared host's stalls alone do to a p99."""
    rng = np.random.default_rng(1)
    A = rng.normal(size=(64, 6, 6))

    def work(reps: int) -> None:
        for _ in range(reps):
            np.linalg.eigh(A @ np.swapaxes(A, -1, -2))

    t0 = time.perf_counter()
    work(50)
    reps = max(1, round(50 * target_s / max(time.perf_counter() - t0, 1e-9)))
    wall, cpu = [], []
    for _ in range(cycles):
        c0, t0 = time.thread_time(), time.perf_counter()
        work(reps)
        t1, c1 = time.perf_counter(), time.thread_time()
        wall.append(t1 - t0)
        cpu.append(c1 - c0)
    return wall, cpu


SECTIONS: tuple[tuple[str, str, str], ...] = (
    # (label, module, attribute path): the evaluator's steps, then what they call, in cycle order
    ("Evaluator.evaluate", "robots.selection.evaluator", "Evaluator.evaluate"),
    ("  predict (§A + deviations)", "robots.prediction.trajectory_predictor", "TrajectoryPredictor.predict"),
    ("  sample_cycle", "robots.selection.evaluator", "sample_cycle"),
    ("    sample_distribution", "robots.selection.cycle_samples", "sample_distribution"),
    ("    step_directions", "robots.selection.cycle_samples", "step_directions"),
    ("  _candidates (steps 2-5)", "robots.selection.evaluator", "Evaluator._candidates"),
    ("    CandidateIkSolver.solve", "robots.selection.candidate_ik", "CandidateIkSolver.solve"),
    ("      ik_arms (stage A + B)", "robots.selection.candidate_ik", "ik_arms_indexed_all"),
    ("    joint_limit_indices", "robots.selection.evaluator", "joint_limit_indices"),
    ("    candidate_dexterity", "robots.selection.evaluator", "candidate_dexterity"),
    ("      chain_frames (FK)", "robots.kinematics.arm_model", "ArmModel.chain_frames"),
    ("      object_jacobians_indexed", "robots.kinematics.arm_model", "ArmModel.object_jacobians_indexed"),
    ("      scaled_gram_factors", "robots.selection.candidate_dexterity", "scaled_gram_factors"),
    ("      dexterity_kernel (Eqs. 4-8)", "robots.selection.candidate_dexterity", "dexterity_kernel"),
    ("    distances (§D)", "robots.selection.candidate_distances", "CandidateDistanceQuery.measure"),
    ("      capsule_segments_at", "robots.kinematics.arm_model", "ArmModel.capsule_segments_at"),
    ("      scene.link_distances", "robots.collision.collision_scene", "CollisionScene.link_distances"),
    ("      arm_clearances", "robots.selection.candidate_distances", "arm_clearances"),
    ("    candidate_indices", "robots.selection.evaluator", "candidate_indices"),
    ("  robot_evaluation", "robots.selection.evaluator", "robot_evaluation"),
    ("  deviations' observe (p and q)", "robots.prediction.prediction_deviation", "PredictionDeviation.observe"),
)


def section_table(rig: CycleRig, cycles: int) -> list[tuple[str, float, float]]:
    """(label, median per cycle [s], calls per cycle) of each of :data:`SECTIONS` over ``cycles`` cycles.

    Inclusive wall time: a section's time contains the sections it calls. The wrappers are removed after.
    """
    totals: dict[str, float] = dict.fromkeys((label for label, _, _ in SECTIONS), 0.0)
    calls: dict[str, int] = dict.fromkeys(totals, 0)
    restore: list[tuple[object, str, object]] = []
    for label, module, path in SECTIONS:
        owner: object = importlib.import_module(module)
        *parents, name = path.split(".")
        for p in parents:
            owner = getattr(owner, p)
        original = getattr(owner, name)

        def timed(*a: object, _f: Callable[..., object] = original, _l: str = label, **k: object) -> object:
            t0 = time.perf_counter()
            try:
                return _f(*a, **k)
            finally:
                totals[_l] += time.perf_counter() - t0
                calls[_l] += 1

        restore.append((owner, name, original))
        setattr(owner, name, functools.wraps(original)(timed))
    per_cycle: dict[str, list[float]] = {label: [] for label in totals}
    try:
        for c in range(5):
            rig.ev.evaluate(rig.input(c))
        for c in range(5, 5 + cycles):
            inp = rig.input(c)
            before = dict(totals)
            rig.ev.evaluate(inp)
            for label in totals:
                per_cycle[label].append(totals[label] - before[label])
    finally:
        for owner, name, original in reversed(restore):
            setattr(owner, name, original)
    n_calls = 5 + cycles
    return [(label, statistics.median(per_cycle[label]), calls[label] / n_calls) for label in totals]


def _ms(x: float) -> str:
    return f"{1e3 * x:8.2f}"


def _stats(ts: list[float]) -> tuple[float, float]:
    a = np.array(ts)
    return float(np.median(a)), float(np.percentile(a, 99))


def _load() -> str:
    return "load avg " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def main(argv: list[str] | None = None) -> None:
    warm_up()  # compile or load every kernel first: no timing includes a compilation
    args = sys.argv[1:] if argv is None else argv
    quick = "--quick" in args
    main_cycles = 100 if quick else 3000  # a stable p99: a host stall lands in ~0.5 % of cycles
    for a in args:
        if a.startswith("--cycles="):
            main_cycles = int(a.split("=", 1)[1])
    scale_cycles = 20 if quick else 60
    print(f"selection cycle benchmark, {_load()}, {os.cpu_count()} cores")
    if "--sections" in args:
        tables = {
            label: section_table(CycleRig(load_cell("inspection"), holding=holding), main_cycles)
            for label, holding in (("holding", True), ("all grasps", False))
        }
        print(f"median wall time per cycle of each section [ms] (inclusive), {main_cycles} cycles; calls/cycle")
        print(f"{'section':<34}" + "".join(f"{label:>12}{'calls':>7}" for label in tables))
        for row in range(len(SECTIONS)):
            name = SECTIONS[row][0]
            print(f"{name:<34}" + "".join(f"{_ms(t[row][1]):>12}{t[row][2]:>7.1f}" for t in tables.values()))
        print(f"\n{_load()}")
        return
    base = load_cell("inspection")
    m = base.method
    print(
        f"inspection cell: k = {m.prediction.horizon_steps}, N = {m.dexterity.samples_next}, "
        f"M = {m.dexterity.samples_current}, {main_cycles} cycles\n"
    )
    print("wall: perf_counter; cpu: the calling thread's CPU time (thread_time), the goal's measure")
    print(
        f"{'case':<22}{'cand.':>6}{'configs':>8}{'median ms':>11}{'p99 ms':>9}{'cpu med':>9}{'cpu p99':>9}"
        f"{'loop ms':>10}{'floor ms':>10}{'loop/cycle':>11}{'cycle/floor':>12}"
    )
    obj = load_cell("inspection").object
    n_g = n_grasps(obj)
    free = n_g - len(same_face_grasps(obj, [CycleRig(load_cell("inspection"), holding=True).grasp]))
    for label, holding in ((f"holding (1 + {free})", True), (f"all grasps ({n_g} + {n_g})", False)):
        rig = CycleRig(load_cell("inspection"), holding=holding)
        ts, cs = time_cycles(rig, main_cycles)
        med, p99 = _stats(ts)
        cmed, cp99 = _stats(cs)
        inp = rig.input(main_cycles + 5)
        n_cfg = rig.configurations_per_cycle(inp)
        cand = sum(len(rig.ev.candidate_grasps(r, inp)) for r in inp.robots)
        loops = []
        for rep in range(1 if quick else 3):
            inp = rig.input(main_cycles + 10 + rep)
            t0 = time.perf_counter()
            evaluate_reference(rig.ev, inp)
            loops.append(time.perf_counter() - t0)
            rig.ev.evaluate(inp)
        loop = statistics.median(loops)
        floor = floor_time(rig, n_cfg)
        print(
            f"{label:<22}{cand:>6}{n_cfg:>8}{_ms(med):>11}{_ms(p99):>9}{_ms(cmed):>9}{_ms(cp99):>9}"
            f"{_ms(loop):>10}{_ms(floor):>10}{loop / med:>11.1f}{med / floor:>12.2f}"
        )
        probe_wall, probe_cpu = host_probe(main_cycles, med)
        (probe_med, probe_p99), (probe_cmed, probe_cp99) = _stats(probe_wall), _stats(probe_cpu)
        print(
            f"{'  host probe':<36}{_ms(probe_med):>11}{_ms(probe_p99):>9}{_ms(probe_cmed):>9}{_ms(probe_cp99):>9}"
            f"   (a fixed numpy workload as long as the median cycle: the host's own p99), {_load()}"
        )

    print(f"\nscaling ({scale_cycles} cycles each, nobody holding: every robot on every allowed grasp)")
    print(f"{'parameter':<14}{'value':>6}{'cand.':>7}{'median ms':>11}{'p99 ms':>9}{'cpu med':>9}{'cpu p99':>9}")
    rows: list[tuple[str, int, Callable[[], CycleRig]]] = []
    for n in (1, 2, 3, 4):
        rows.append(("robots", n, lambda n=n: CycleRig(_extra_robots(load_cell("inspection"), n), holding=False)))  # type: ignore[misc]
    for g in (1, 2, 4, 6):
        rows.append(("grasps", g, lambda g=g: CycleRig(load_cell("inspection"), holding=False, n_grasps=g)))  # type: ignore[misc]
    for k in (1, 3, 5, 10):

        def rig_k(k: int = k) -> CycleRig:
            c = load_cell("inspection")
            c.method.prediction.horizon_steps = k
            return CycleRig(c, holding=False)

        rows.append(("k", k, rig_k))
    for nm in (4, 8, 16, 32):

        def rig_n(nm: int = nm) -> CycleRig:
            c = load_cell("inspection")
            c.method.dexterity.samples_next = nm
            c.method.dexterity.samples_current = nm
            return CycleRig(c, holding=False)

        rows.append(("N = M", nm, rig_n))
    for name, value, make in rows:
        rig = make()
        ts, cs = time_cycles(rig, scale_cycles, warmup=3)
        (med, p99), (cmed, cp99) = _stats(ts), _stats(cs)
        inp = rig.input(0)
        cand = sum(len(rig.ev.candidate_grasps(r, inp)) for r in inp.robots)
        print(f"{name:<14}{value:>6}{cand:>7}{_ms(med):>11}{_ms(p99):>9}{_ms(cmed):>9}{_ms(cp99):>9}")
    print(f"\n{_load()}")


if __name__ == "__main__":
    main()
