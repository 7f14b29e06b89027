"""The deviation trackers' compiled bookkeeping equals the numpy formulas of §A it replaced, to rounding.

References written here with se3's numpy functions: the geodesic interpolation between two observed
orientations, the body-frame error ``log(q_pred⁻¹ ⊗ q_actual)``, the RMS over a sliding window."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from config.schema import PredictionConfig
from robots.geometry.se3 import quat_conjugate, quat_exp, quat_log, quat_multiply, quat_normalize
from robots.prediction.prediction_deviation import CartesianPredictionDeviation, JointPredictionDeviation

T_S = 0.144
CFG = PredictionConfig(horizon_steps=4, min_error_samples=1, deviation_floor_fraction=0.0)  # the plain RMS


def _pose_rows(rng: np.random.Generator, n: int) -> np.ndarray:
    q = quat_exp(rng.normal(scale=1.0, size=(n, 3))) * rng.choice([-1.0, 1.0], size=(n, 1))
    return np.concatenate([rng.normal(scale=0.3, size=(n, 3)), q * rng.uniform(0.999, 1.001, (n, 1))], axis=1)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), frac=st.floats(0.05, 0.95))
def test_cartesian_error_of_interpolated_samples_equals_se3(seed: int, frac: float) -> None:
    rng = np.random.default_rng(seed)
    k = CFG.horizon_steps
    dev = CartesianPredictionDeviation(CFG, step_s=T_S)
    predicted = _pose_rows(rng, k + 1)
    dev.record(1.0, predicted)
    # two samples around every predicted point (faster than T_s): each point is interpolated between them
    tp = 1.0 + np.arange(1, k + 1) * T_S
    t = np.sort(np.concatenate([tp - frac * 0.05, tp + (1.0 - frac) * 0.05]))
    actual = _pose_rows(rng, t.size)
    assert dev.observe(t, actual) == k
    s = (tp - t[0::2]) / (t[1::2] - t[0::2])
    v0, v1 = actual[0::2], actual[1::2]
    q0 = quat_normalize(v0[:, 3:])
    q = quat_multiply(q0, quat_exp(s[:, None] * quat_log(quat_multiply(quat_conjugate(q0), v1[:, 3:]))))
    p = (1.0 - s[:, None]) * v0[:, :3] + s[:, None] * v1[:, :3]
    dp = p - predicted[1:, :3]
    dr = quat_log(quat_multiply(quat_conjugate(quat_normalize(predicted[1:, 3:])), quat_normalize(q)))
    expected = np.abs(np.concatenate([dp, dr], axis=1))  # one error per step: RMS = |e|
    np.testing.assert_allclose(dev.std()[1:], expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(dev.error_counts(), [0, 1, 1, 1, 1])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), cycles=st.integers(1, 90), window=st.integers(1, 12))
def test_joint_rms_over_the_sliding_window_equals_numpy(seed: int, cycles: int, window: int) -> None:
    """A service-like run (one sample and one prediction per cycle, more cycles than the pending ring holds):
    the errors of every step are actual − predicted, their RMS over the last ``window``."""
    rng = np.random.default_rng(seed)
    k = CFG.horizon_steps
    dev = JointPredictionDeviation(CFG, step_s=T_S, max_error_samples=window)
    actual = rng.normal(size=(cycles, 6))
    predictions = rng.normal(size=(cycles, k + 1, 6))
    errors: list[list[np.ndarray]] = [[] for _ in range(k + 1)]
    for c in range(cycles):
        dev.observe(np.array([c * T_S]), actual[c][None])
        for i in range(1, k + 1):
            if c - i >= 0:
                errors[i].append(actual[c] - predictions[c - i, i])
        dev.record(c * T_S, predictions[c])
    std = dev.std()
    for i in range(1, k + 1):
        if errors[i]:
            e = np.array(errors[i][-window:])
            np.testing.assert_allclose(std[i], np.sqrt(np.mean(e * e, axis=0)), rtol=1e-12)
        else:
            np.testing.assert_allclose(std[i], CFG.prior_joint_std)
    assert dev.error_counts().tolist() == [0] + [min(len(errors[i]), window) for i in range(1, k + 1)]
