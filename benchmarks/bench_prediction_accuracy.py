"""§III-A predictor accuracy per horizon step on synthetic operator paths, and the cost of one cycle's calls.

Run: ``python -m benchmarks.prediction_accuracy``. The operator is sampled at T_s = 0.144 s (as the
service does), k = 5; each path is run through the predictor as the service would (a sliding window of 25
samples, one new sample per cycle) and the position / orientation errors against the noise-free path are
averaged per step. Also timed: one ``predict`` call, and the batched joint-limit index for
2 robots × 6 grasps × (k+1) points.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from config.schema import PredictionConfig
from robots.compiled import warm_up
from robots.geometry.se3 import quat_angle_between, quat_exp
from robots.indices.joint_limit_index import weighted_joint_limit_index_batch
from robots.prediction.trajectory_predictor import TrajectoryPredictor
from robots.selection.selection_result import OperatorTrajectory

Array = npt.NDArray[np.float64]
T_S = 0.144
CFG = PredictionConfig()
N_CYCLES = 300
HISTORY = 25


def _times(n: int) -> Array:
    """(n,) sample times at T_s [s]."""
    return np.asarray(np.arange(n) * T_S, dtype=np.float64)


def _line(t: Array) -> tuple[Array, Array]:
    p = np.stack([0.1 * t, 0.05 * t, 0.3 + 0 * t], axis=1)
    return p, np.tile([1.0, 0.0, 0.0, 0.0], (t.size, 1))


def _circle(t: Array) -> tuple[Array, Array]:
    r, w = 0.2, 1.5  # 0.3 m/s, 0.45 m/s² centripetal
    p = np.stack([r * np.cos(w * t), r * np.sin(w * t), 0.3 + 0 * t], axis=1)
    return p, np.tile([1.0, 0.0, 0.0, 0.0], (t.size, 1))


def _inspection(t: Array) -> tuple[Array, Array]:
    """Slow drift with the object turned about a wobbling axis (mostly rotation, as in Fig. 8)."""
    p = np.stack([0.02 * np.sin(0.5 * t), 0 * t, 0.3 + 0 * t], axis=1)
    rotvec = np.stack([0.6 * np.sin(0.4 * t), 0.3 * np.sin(0.7 * t), 0.5 * t], axis=1)
    return p, quat_exp(rotvec)


PATHS: dict[str, tuple[Callable[[Array], tuple[Array, Array]], float]] = {
    "line 0.11 m/s": (_line, 0.0),
    "line + 1 mm noise": (_line, 0.001),
    "circle r 0.2 m, 0.45 m/s²": (_circle, 0.0),
    "circle + 1 mm noise": (_circle, 0.001),
    "inspection rotation": (_inspection, 0.0),
}


def _run(path: Callable[[Array], tuple[Array, Array]], noise: float) -> tuple[Array, Array, Array, float]:
    rng = np.random.default_rng(0)
    t_all = _times(N_CYCLES + CFG.horizon_steps + 1)
    p_true, q_true = path(t_all)
    p_meas = np.asarray(p_true + rng.normal(0.0, noise, p_true.shape), dtype=np.float64)
    predictor = TrajectoryPredictor(CFG, selection_period_s=T_S)
    pos_err, rot_err, windows = [], [], []
    for end in range(HISTORY, N_CYCLES):
        sl = slice(end - HISTORY, end)
        pred = predictor.predict(OperatorTrajectory(t_all[sl], p_meas[sl], q_true[sl]))
        future = slice(end - 1, end + CFG.horizon_steps)
        pos_err.append(np.linalg.norm(pred.positions - p_true[future], axis=1))
        rot_err.append(quat_angle_between(pred.orientations_wxyz, q_true[future]))
        windows.append(pred.window)
    learnt = predictor.deviation.std()
    return np.mean(pos_err, axis=0), np.mean(rot_err, axis=0), learnt, float(np.mean(windows))


def _time_it(fn: Callable[[], object], repeat: int = 300) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t0) / repeat


def main() -> None:
    warm_up()  # compile or load every kernel first: no timing includes a compilation
    k = CFG.horizon_steps
    steps = " ".join(f"{'i=' + str(i):>7}" for i in range(1, k + 1))
    print(f"mean position error [mm] vs the noise-free path, T_s = {T_S} s, k = {k}")
    print(f"{'path':28} {'n':>5} {steps}   learnt d_i (x) [mm]")
    rot_rows = []
    for name, (path, noise) in PATHS.items():
        pos, rot, learnt, window = _run(path, noise)
        errs = " ".join(f"{1e3 * e:7.2f}" for e in pos[1:])
        print(f"{name:28} {window:5.1f} {errs}   " + " ".join(f"{1e3 * d:.1f}" for d in learnt[1:, 0]))
        rot_rows.append(f"{name:28} {'':5} " + " ".join(f"{np.degrees(e):7.2f}" for e in rot[1:]))
    print()
    print("mean orientation error [deg]")
    print("\n".join(rot_rows))
    print()
    t = _times(HISTORY)
    p, q = _circle(t)
    traj = OperatorTrajectory(t, p, q)
    predictor = TrajectoryPredictor(CFG, selection_period_s=T_S)
    rng = np.random.default_rng(1)
    theta = rng.uniform(-3.0, 3.0, (2, 6, k + 1, 6))
    lo, up = np.full(6, -2.8), np.full(6, 2.8)
    dp = np.full((2, 6, k + 1, 6), 0.02)
    print(f"{'call':50} {'time [µs]':>10}")
    t_pred = _time_it(lambda: predictor.predict(traj))
    print(f"{'TrajectoryPredictor.predict (25 samples, learn)':50} {1e6 * t_pred:10.1f}")
    t_jl = _time_it(lambda: weighted_joint_limit_index_batch(theta, lo, up, dp, b=4.0))
    print(f"{'joint-limit index, 2 robots x 6 grasps x (k+1)':50} {1e6 * t_jl:10.1f}")


if __name__ == "__main__":
    main()
