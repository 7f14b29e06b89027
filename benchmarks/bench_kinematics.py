"""FK + object Jacobian per configuration: ArmModel batched (numpy) vs bare pinocchio calls in a Python loop.

Run: ``python -m benchmarks.bench_kinematics`` (prints configurations/s; best of a few repeats).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial

import numpy as np
import pinocchio as pin

from config.schema import GripperConfig, Pose, RobotConfig
from robots.compiled import warm_up
from robots.geometry.se3 import pose_matrix
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import T_tool_object, cube_grasps


def best_time(fn: Callable[[], object], repeats: int) -> float:
    """Smallest wall time [s] of ``repeats`` calls."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    warm_up()  # compile or load every kernel first: no timing includes a compilation
    arm = ArmModel(
        RobotConfig(id="R1", base=Pose(position=(0.4, 0.0, 0.0), orientation=(0.0, 0.0, 0.0, 1.0))),
        GripperConfig(),
    )
    T_to = T_tool_object(cube_grasps(0.06)[4])
    model = pin.Model(arm.model)
    flange = model.frames[model.getFrameId("flange")]
    placement = flange.placement * pin.SE3(arm.T_flange_tool @ T_to)
    obj = model.addFrame(pin.Frame("object", flange.parentJoint, placement, pin.FrameType.OP_FRAME))
    data = model.createData()
    rng = np.random.default_rng(0)
    T_to_each = pose_matrix(rng.uniform(-0.1, 0.1, (10_000, 3)), rng.normal(size=(10_000, 4)))

    rows: list[tuple[str, int, float]] = []
    for n in (1_000, 10_000):
        Q = rng.uniform(arm.q_lower, arm.q_upper, (n, 6))

        def pinocchio_loop(Q: np.ndarray = Q) -> None:
            for q in Q:
                pin.forwardKinematics(model, data, q)
                pin.updateFramePlacement(model, data, obj)
                pin.computeFrameJacobian(model, data, q, obj, pin.LOCAL_WORLD_ALIGNED)

        repeats = 5 if n == 1_000 else 3
        cases: dict[str, Callable[[], object]] = {
            "pinocchio loop: forwardKinematics + computeFrameJacobian": pinocchio_loop,
            "ArmModel.object_poses_and_jacobians (one grasp)": partial(arm.object_poses_and_jacobians, Q, T_to),
            "ArmModel.object_poses_and_jacobians (grasp per row)": partial(
                arm.object_poses_and_jacobians, Q, T_to_each[:n]
            ),
            "ArmModel.object_jacobians": partial(arm.object_jacobians, Q, T_to),
            "ArmModel.tool_poses (FK only)": partial(arm.tool_poses, Q),
            "ArmModel.capsule_segments": partial(arm.capsule_segments, Q),
        }
        for name, fn in cases.items():
            fn()  # warm up
            rows.append((name, n, best_time(fn, repeats)))

    print(f"{'case':58s} {'n':>7s} {'time [ms]':>10s} {'µs/config':>10s} {'configs/s':>12s}")
    for name, n, t in rows:
        print(f"{name:58s} {n:7d} {1e3 * t:10.2f} {1e6 * t / n:10.3f} {n / t:12,.0f}")


if __name__ == "__main__":
    main()
