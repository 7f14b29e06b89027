"""Time of one CellController.tick (budget: T_c = 18 ms per tick for every arm) in each handover phase.

Run: ``python -m benchmarks.cell_controller_tick``. Two RX60s 1.0 m apart, the cube between them, a camera
looking at it from −y and a table below it; R2 takes the object over from R1 with simulated grippers
(closed/open 5 ticks after the command).
"""

from __future__ import annotations

import math
import time
from collections import defaultdict

import numpy as np

from config.schema import BoxObstacle, CameraConfig, CellConfig, ObjectConfig, Pose, RobotConfig
from robots.collision.collision_scene import CollisionScene
from robots.geometry.se3 import translation
from robots.kinematics.arm_model import ArmModel
from robots.planning.cell_controller import CellController
from robots.selection.selection_result import PredictedTrajectory, RobotEvaluation, SelectionResult

T_C = 0.018


def _cell() -> CellConfig:
    c = math.cos(-math.pi / 4)
    return CellConfig(
        name="bench",
        robots=[
            RobotConfig(id="R1", base=Pose(position=(-0.5, 0.0, 0.0))),
            RobotConfig(id="R2", base=Pose(position=(0.5, 0.0, 0.0), orientation=(0.0, 0.0, 0.0, 1.0))),
        ],
        object=ObjectConfig(initial_pose=Pose(position=(0.1, 0.0, 0.3)), initial_holder="R1", initial_grasp=1),
        camera=CameraConfig(pose=Pose(position=(0.1, -0.6, 0.2), orientation=(c, -c, 0.0, 0.0))),
        obstacles=[BoxObstacle(name="table", pose=Pose(position=(0.0, 0.0, -0.05)), size=(0.4, 0.4, 0.1))],
    )


def _selection(t: float) -> SelectionResult:
    def ev(rid: str, g: int) -> RobotEvaluation:
        return RobotEvaluation(rid, g, None, 1.0, np.ones(6), 1.0, 1.0, 5.0, 0.5, 0.9, 1.0, 0.0, 1.0, True, None)

    pred = PredictedTrajectory(
        np.array([t]), np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]), np.zeros((1, 6)), 0.0, 4
    )
    return SelectionResult(t, "R2", None, pred, {"R1": ev("R1", 1), "R2": ev("R2", 4)})


def main() -> None:
    cell = _cell()
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    ctl = CellController(cell, arms, CollisionScene(cell))
    commanded = {"R1": True, "R2": False}
    since = {"R1": 99, "R2": 99}
    last = dict(ctl.initial_q)
    times: dict[str, list[float]] = defaultdict(list)
    ctl.on_selection(_selection(0.0))
    for k in range(2000):
        t = k * T_C
        states = {
            r: ("closed" if commanded[r] else "open")
            if since[r] >= 5
            else ("closing" if commanded[r] else "opening")
            for r in commanded
        }
        target = translation(0.1, 0.005 * t, 0.3)
        t0 = time.perf_counter()
        out = ctl.tick(t, last, states, target)
        times[str(out.transfer.phase)].append(time.perf_counter() - t0)
        for r in commanded:
            since[r] = 0 if out.gripper[r] != commanded[r] else since[r] + 1
            commanded[r] = out.gripper[r]
        last = dict(out.commands)
        if k > 10 and not ctl.transfer_running and len(times) > 1 and len(times["none"]) > 200:
            break
    print(f"{'phase':<10} {'ticks':>6} {'median ms':>10} {'p99 ms':>8} {'max ms':>8}")
    for phase, ts in times.items():
        a = np.array(ts) * 1e3
        print(f"{phase:<10} {a.size:>6} {np.median(a):>10.3f} {np.percentile(a, 99):>8.3f} {a.max():>8.3f}")
    print(f"active after the run: {ctl.active_id} (budget per tick: {T_C * 1e3:.0f} ms)")


if __name__ == "__main__":
    main()
