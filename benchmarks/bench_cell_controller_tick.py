"""Time of one CellController.tick (budget: T_c = 18 ms per tick for every arm) in each handover phase.

Run: ``python -m benchmarks.bench_cell_controller_tick [--runs N] [--acceleration-limits on|off]`` (default on).
Two RX60s 1.0 m apart, the cube between
them held by R1 (−x face), a table below it and a camera on the table looking up at the cube's bottom face
(a camera in front of the cube, on −y, would have R1's open finger in its line of sight: the release would
wait forever). The operator's target drifts along +y at 5 mm/s throughout. The selection (every T_s = 8 ticks)
first keeps R1 (R2 moves to its idle posture and then stands still: the steady "none" state), then picks R2,
which takes the object over with simulated grippers (closed/open 5 ticks after the command); then R1 moves
away to its idle posture and stands still; at the end the target stops ("none: target still").

Rows: every handover phase, and the "none" ticks split into those where the idle arm moves and those where it
stands still (the steady state: the active arm tracking a moving target, the idle arm still). The VM is noisy:
compare medians of several runs made in the same minute.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from config.schema import BoxObstacle, CameraConfig, CellConfig, ObjectConfig, Pose, RobotConfig
from robots.collision.collision_scene import CollisionScene
from robots.compiled import warm_up
from robots.geometry.se3 import translation
from robots.kinematics.arm_model import ArmModel
from robots.planning.cell_controller import CellController, ControllerOutput
from robots.selection.selection_result import PredictedTrajectory, RobotEvaluation, SelectionResult

T_C = 0.018
"""Command period [s]."""
SELECTION_EVERY = 8
"""Ticks per selection period (T_s = 144 ms)."""
TICKS_BEFORE = 150
"""Ticks with R1 selected before the selection picks R2."""
TICKS_AFTER = 300
"""Ticks after the handover ended."""
TICKS_STILL = 100
"""Then ticks with the target held still (the operator lets go of the SpaceMouse)."""
GRIPPER_TICKS = 5
"""A simulated gripper reports closed/open this many ticks after the command."""


def bench_cell(*, acceleration_limits: bool = True) -> CellConfig:
    """The benchmark's cell (see module); ``acceleration_limits``: the robots' switch (False: speed only)."""
    return CellConfig(
        name="bench",
        robots=[
            RobotConfig(id="R1", base=Pose(position=(-0.5, 0.0, 0.0)), acceleration_limits=acceleration_limits),
            RobotConfig(
                id="R2",
                base=Pose(position=(0.5, 0.0, 0.0), orientation=(0.0, 0.0, 0.0, 1.0)),
                acceleration_limits=acceleration_limits,
            ),
        ],
        object=ObjectConfig(initial_pose=Pose(position=(0.1, 0.0, 0.3)), initial_holder="R1", initial_grasp=1),
        # on the table top, optical axis (camera +z) straight up at the cube
        camera=CameraConfig(pose=Pose(position=(0.1, 0.0, 0.02))),
        obstacles=[BoxObstacle(name="table", pose=Pose(position=(0.0, 0.0, -0.05)), size=(0.4, 0.4, 0.1))],
    )


def _selection(t: float, selected: str) -> SelectionResult:
    def ev(rid: str, g: int) -> RobotEvaluation:
        return RobotEvaluation(rid, g, None, 1.0, np.ones(6), 1.0, 1.0, 5.0, 0.5, 0.9, 1.0, 0.0, 1.0, True, None)

    pred = PredictedTrajectory(
        np.array([t]), np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]), np.zeros((1, 6)), 0.0, 4
    )
    return SelectionResult(t, selected, None, pred, {"R1": ev("R1", 1), "R2": ev("R2", 4)})


@dataclass(frozen=True)
class TickRecord:
    """One tick of the scenario."""

    k: int
    """Tick index."""
    label: str
    """The phase after the tick; "none" split into "none: idle moving" / "none: idle still"."""
    elapsed_s: float
    """Wall time of ``CellController.tick`` [s]."""
    output: ControllerOutput


def scenario(cell: CellConfig | None = None) -> Iterator[TickRecord]:
    """Run the benchmark's scenario (see module) on ``cell`` (default :func:`bench_cell`), one record per tick."""
    cell = bench_cell() if cell is None else cell
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    ctl = CellController(cell, arms, CollisionScene(cell))
    commanded = {"R1": True, "R2": False}
    since = {"R1": 99, "R2": 99}
    last = dict(ctl.initial_q)
    selected = "R1"
    after = 0
    k = 0
    t_still: float | None = None
    while after < TICKS_AFTER + TICKS_STILL:
        t = k * T_C
        if after >= TICKS_AFTER and t_still is None:
            t_still = t
        if k == TICKS_BEFORE:
            selected = "R2"
        if k % SELECTION_EVERY == 0:
            ctl.on_selection(_selection(t, selected), time_s=t)
        states = {
            r: ("closed" if commanded[r] else "open")
            if since[r] >= GRIPPER_TICKS
            else ("closing" if commanded[r] else "opening")
            for r in commanded
        }
        target = translation(0.1, 0.005 * (t if t_still is None else t_still), 0.3)
        t0 = time.perf_counter()
        out = ctl.tick(t, last, states, target)
        elapsed = time.perf_counter() - t0
        label = str(out.transfer.phase)
        if label == "none":
            idle = [r for r in out.commands if r != out.active_id]
            moved = any(float(np.max(np.abs(out.commands[r] - last[r]))) > 0.0 for r in idle)
            label = "none: idle moving" if moved else "none: idle still"
            if t_still is not None:
                label = "none: target still"
            if k > TICKS_BEFORE:
                after += 1
        for r in commanded:
            since[r] = 0 if out.gripper[r] != commanded[r] else since[r] + 1
            commanded[r] = out.gripper[r]
        last = dict(out.commands)
        yield TickRecord(k, label, elapsed, out)
        k += 1


def main() -> None:
    warm_up()  # compile or load every kernel first: no timing includes a compilation
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="scenario runs (medians compared across runs)")
    parser.add_argument("--acceleration-limits", choices=("on", "off"), default="on")
    args = parser.parse_args()
    cell = bench_cell(acceleration_limits=args.acceleration_limits == "on")
    per_run: list[dict[str, list[float]]] = []
    active = None
    for _ in range(args.runs):
        times: dict[str, list[float]] = defaultdict(list)
        for rec in scenario(cell):
            times[rec.label].append(rec.elapsed_s * 1e3)
            active = rec.output.active_id
        per_run.append(times)
    phases = list(per_run[0])
    runs_hdr = " ".join(f"{'run ' + str(i + 1):>7}" for i in range(args.runs))
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'phase':<18} {'ticks':>6} {runs_hdr}  {'median':>7} {'p99':>7} {'max':>7}   [ms]")
    for phase in phases:
        medians = " ".join(f"{np.median(r[phase]):>7.3f}" for r in per_run)
        a = np.concatenate([np.asarray(r[phase]) for r in per_run])
        print(
            f"{phase:<18} {len(per_run[0][phase]):>6} {medians}  {np.median(a):>7.3f} "
            f"{np.percentile(a, 99):>7.3f} {a.max():>7.3f}"
        )
    print(f"active after the run: {active} (budget per tick: {T_C * 1e3:.0f} ms)")


if __name__ == "__main__":
    main()
