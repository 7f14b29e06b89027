"""Poses per second of the RX60 IK: batched OPW, OPW one pose at a time, pinocchio's iterative DLS.

Run: ``python -m benchmarks.bench_inverse_kinematics``.
All methods solve the same random reachable poses: pinocchio FK of uniform random q within the URDF limits.
Goal (kin-ik brief): batched OPW ≥ 100,000 poses/s. Goal (issue #4): one pose per call (the 18 ms command
tick's IK) ≤ 80 µs. Both run the same numba kernel (robots/kinematics/opw_kernels.py), warmed up first.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np
import pinocchio as pin

from config.loader import load_cell
from robots.compiled import warm_up
from robots.geometry.se3 import pose_inverse
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps
from robots.kinematics.opw_inverse_kinematics import opw_inverse_kinematics

URDF = Path(__file__).resolve().parents[1] / "robots" / "description" / "rx60.urdf"


def random_reachable_poses(model: pin.Model, n: int, seed: int = 0) -> np.ndarray:
    """(n, 4, 4) T_base_flange: pinocchio FK of uniform random q within the limits."""
    data = model.createData()
    flange = model.getFrameId("flange")
    rng = np.random.default_rng(seed)
    Q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (n, model.nq))
    T = np.empty((n, 4, 4))
    for i, q in enumerate(Q):
        pin.framesForwardKinematics(model, data, q)
        T[i] = data.oMf[flange].homogeneous
    return T


def best_time(fn: Callable[[], object], repeats: int) -> float:
    """Best wall-clock time of ``repeats`` calls [s]."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def dls_ik(model: pin.Model, data: pin.Data, T_target: np.ndarray) -> tuple[bool, int]:
    """pinocchio's classic damped-least-squares IK example loop from the neutral configuration.

    Damping 1e-6, step dt 0.1, at most 1000 iterations, converged when ‖log6(error)‖ < 1e-9.
    Returns (converged, iterations).
    """
    joint_id = model.getJointId("joint_6")  # the flange frame sits on joint 6 with an identity placement
    oMdes = pin.SE3(T_target[:3, :3], T_target[:3, 3])
    q = pin.neutral(model)
    eps, it_max, dt, damp = 1e-9, 1000, 1e-1, 1e-6
    for i in range(it_max + 1):
        pin.forwardKinematics(model, data, q)
        iMd = data.oMi[joint_id].actInv(oMdes)
        err = pin.log(iMd).vector
        if np.linalg.norm(err) < eps:
            return True, i
        if i == it_max:
            break
        J = pin.computeJointJacobian(model, data, q, joint_id)
        J = -pin.Jlog6(iMd.inverse()) @ J
        v = -J.T @ np.linalg.solve(J @ J.T + damp * np.eye(6), err)
        q = pin.integrate(model, q, v * dt)
    return False, it_max


def arm_ik_rows(calls: int = 2_000) -> list[tuple[str, int, float, str]]:
    """``ArmModel.ik`` of one object pose (the command tick's call), validated and not; and of 4 poses (the
    reach check's free grasps). µs per call in the notes."""
    cell = load_cell("inspection")
    arm = ArmModel(cell.robots[0], cell.gripper)
    T_tool_object = pose_inverse(np.asarray(object_grasps(cell.object)))
    rng = np.random.default_rng(1)
    Q = rng.uniform(arm.q_lower, arm.q_upper, (calls, 6))
    T_wo = arm.object_poses(Q, T_tool_object[3])
    q_ref = np.asarray(cell.robots[0].home_q, dtype=np.float64)
    rows = []
    for validate in (True, False):
        t = best_time(
            lambda v=validate: [  # type: ignore[misc]
                arm.ik(T_wo[i : i + 1], T_tool_object[[3]], q_ref, validate=v) for i in range(calls)
            ],
            repeats=3,
        )
        name = f"ArmModel.ik n = 1 {'validated' if validate else 'validate=False'}"
        rows.append((name, calls, calls / t, f"{t / calls * 1e6:.1f} us/call"))
    T4 = [np.broadcast_to(T_wo[i], (4, 4, 4)) for i in range(calls // 4)]
    t = best_time(lambda: [arm.ik(T, T_tool_object[:4], q_ref) for T in T4], repeats=3)
    rows.append(
        ("ArmModel.ik n = 4 validated", calls // 4, calls // 4 / t, f"{t / (calls // 4) * 1e6:.1f} us/call")
    )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dls-poses", type=int, default=200, help="poses for the (slow) iterative IK")
    args = parser.parse_args()
    warm_up()

    model = pin.buildModelFromUrdf(str(URDF))
    T_all = random_reachable_poses(model, 100_000)
    rows: list[tuple[str, int, float, str]] = []

    for n in (10_000, 100_000):
        T = T_all[:n]
        sol = opw_inverse_kinematics(T)  # warm-up, and the check that every pose was solved
        solved = sol.valid.any(axis=1).mean()
        t = best_time(partial(opw_inverse_kinematics, T), repeats=5)
        rows.append(("OPW batched", n, n / t, f"{solved:.1%} solved, {sol.valid.sum(1).mean():.2f} branches"))

    n_single = 2_000
    singles = [T_all[i : i + 1] for i in range(n_single)]
    t = best_time(lambda: [opw_inverse_kinematics(Ti) for Ti in singles], repeats=3)
    rows.append(("OPW one pose per call (n = 1)", n_single, n_single / t, f"{t / n_single * 1e6:.1f} us/call"))
    rows.extend(arm_ik_rows())

    data = model.createData()
    n_dls = args.dls_poses
    t0 = time.perf_counter()
    results = [dls_ik(model, data, T_all[i]) for i in range(n_dls)]
    t = time.perf_counter() - t0
    converged = [it for ok, it in results if ok]
    note = f"{len(converged) / n_dls:.0%} converged"
    if converged:
        note += f", median {int(np.median(converged))} iterations"
    rows.append(("pinocchio DLS (1000 it, eps 1e-9)", n_dls, n_dls / t, note))

    print(f"{'method':40s} {'n':>8s} {'poses/s':>12s}  notes")
    for name, n, rate, note in rows:
        print(f"{name:40s} {n:8d} {rate:12,.0f}  {note}")


if __name__ == "__main__":
    main()
