"""The predictor's compiled arithmetic equals the numpy formulas of §III-A it replaced, to rounding.

References written here with numpy: ``np.linalg.lstsq`` for the fit, se3's quaternion functions for the
constant-ω extrapolation, ``np.median`` / ``np.linalg.norm`` / Python's ``round`` for the window."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from config.schema import PredictionConfig
from robots.geometry.se3 import quat_conjugate, quat_exp, quat_log, quat_multiply, quat_normalize
from robots.prediction.trajectory_predictor import TrajectoryPredictor
from robots.selection.selection_result import OperatorTrajectory

T_S = 0.144
CFG = PredictionConfig(horizon_steps=5, window_min=4, window_max=20, window_gain=2.0)


def _reference(t: np.ndarray, p: np.ndarray, q: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The numpy predictor: lstsq over the last n samples, q(τ) = q_now ⊗ exp(τ·ω)."""
    tau = np.arange(CFG.horizon_steps + 1) * T_S
    tf = t[-n:] - t[-1]
    V = np.stack([np.ones(n), tf, tf**2], axis=1)
    c, *_ = np.linalg.lstsq(V, p[-n:], rcond=None)
    pos = c[0] + tau[:, None] * c[1] + tau[:, None] ** 2 * c[2]
    pos[0] = p[-1]
    qn = q / np.linalg.norm(q, axis=1, keepdims=True)
    omega = quat_log(quat_multiply(quat_conjugate(qn[-2]), qn[-1])) / (t[-1] - t[-2])
    quats = quat_normalize(quat_multiply(qn[-1], quat_exp(tau[:, None] * omega)))
    quats[0] = quat_normalize(qn[-1])
    return pos, quats, float(np.linalg.norm(2.0 * c[2]))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(3, 30), noise=st.sampled_from([0.0, 1e-3, 2e-2]))
def test_prediction_equals_lstsq_and_se3(seed: int, m: int, noise: float) -> None:
    rng = np.random.default_rng(seed)
    t = 5.0 + np.cumsum(rng.uniform(0.8, 1.2, m) * T_S)
    tau = t - t[-1]
    p = rng.normal(scale=0.3, size=3) + tau[:, None] * rng.normal(scale=0.2, size=3)
    p = p + tau[:, None] ** 2 * rng.normal(scale=0.5, size=3) + rng.normal(scale=noise, size=(m, 3))
    q = quat_exp(tau[:, None] * rng.normal(size=3) + rng.normal(scale=noise, size=(m, 3)))
    q = q * rng.uniform(0.9995, 1.0005, size=(m, 1)) * rng.choice([-1.0, 1.0], size=(m, 1))
    predictor = TrajectoryPredictor(CFG, selection_period_s=T_S)
    pred = predictor.predict(OperatorTrajectory(times_s=t, positions=p, orientations_wxyz=q), learn=False)
    n = min(predictor.window_size(t, p), m)
    assert pred.window == n
    pos, quats, accel = _reference(t, p, q, n)
    np.testing.assert_allclose(pred.positions, pos, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(pred.orientations_wxyz, quats, rtol=0.0, atol=1e-14)
    assert abs(pred.acceleration - accel) <= 1e-12 * max(1.0, accel)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(3, 12), accel_samples=st.integers(3, 10))
def test_window_equals_the_numpy_formula(seed: int, m: int, accel_samples: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.5, 1.5, m) * T_S)
    p = rng.normal(scale=rng.choice([1e-4, 1e-2, 0.3]), size=(m, 3))
    predictor = TrajectoryPredictor(CFG, selection_period_s=T_S, accel_samples=accel_samples)
    k = min(accel_samples, m)
    tt, pp = t[-k:], p[-k:]
    dt = float(np.median(np.diff(tt)))
    a = (pp[2:] - 2.0 * pp[1:-1] + pp[:-2]) / dt**2
    n = round(CFG.window_gain / (float(np.mean(np.linalg.norm(a, axis=1))) + predictor.epsilon))
    assert predictor.window_size(t, p) == min(max(n, CFG.window_min), CFG.window_max)


def test_window_rounds_ties_to_even_like_python() -> None:
    # mean‖a‖ = 0 exactly: n = round(gain / ε); gains on a tie (x.5) must round as Python's round does
    for gain, expected in ((0.0125, 12), (0.0135, 14)):  # 12.5 → 12, 13.5 → 14
        cfg = PredictionConfig(horizon_steps=5, window_min=3, window_max=20, window_gain=gain)
        predictor = TrajectoryPredictor(cfg, selection_period_s=T_S, epsilon=1e-3)
        t = np.arange(6) * T_S
        assert predictor.window_size(t, np.zeros((6, 3))) == expected == round(gain / 1e-3)
