"""Learnt deviations d_i / d'_i: prior, RMS convergence to the true error scale, matching by time."""

from __future__ import annotations

import numpy as np
import pytest

from config.schema import PredictionConfig
from robots.geometry.se3 import quat_exp, quat_multiply
from robots.prediction.prediction_deviation import (
    CartesianPredictionDeviation,
    DeviationInputError,
    JointPredictionDeviation,
)

T_S = 0.144
CFG = PredictionConfig(horizon_steps=4, min_error_samples=5, prior_joint_std=0.02, deviation_floor_fraction=0.0)
"""The unfloored running RMS (EQUATIONS.md §A); the floor has its own tests below."""


@pytest.mark.parametrize("fraction", [0.0, 0.5, 1.0])
def test_a_still_operator_drives_the_deviations_to_the_floor_not_to_zero(fraction: float) -> None:
    """Errors of exactly 0 (the object held still, predicted still): d_i falls to ``fraction`` × prior at
    every step i ≥ 1 (0 without a floor), row 0 stays 0; errors above the floor are the plain RMS."""
    cfg = CFG.model_copy(update={"deviation_floor_fraction": fraction})
    dev = CartesianPredictionDeviation(cfg, step_s=T_S)
    prior = np.r_[np.full(3, cfg.prior_position_std), np.full(3, cfg.prior_orientation_std)]
    for step in range(1, cfg.horizon_steps + 1):
        for _ in range(cfg.min_error_samples):
            dev.add_error(step, np.zeros(6))
    std = dev.std()
    np.testing.assert_allclose(std[0], 0.0)
    np.testing.assert_allclose(std[1:], np.broadcast_to(fraction * prior, (cfg.horizon_steps, 6)))
    big = 2.0 * prior
    for _ in range(200):  # the window fills with errors of twice the prior: the floor does not bind
        dev.add_error(1, big)
    np.testing.assert_allclose(dev.std()[1], big)


def test_the_floor_fraction_must_lie_in_0_1() -> None:
    with pytest.raises(ValueError, match="deviation_floor_fraction"):
        PredictionConfig(deviation_floor_fraction=1.5)
    with pytest.raises(DeviationInputError, match="prior_floor_fraction"):
        JointPredictionDeviation.__mro__[1](
            np.ones(6), horizon_steps=3, step_s=T_S, min_error_samples=1, prior_floor_fraction=-0.1
        )


def test_joint_deviation_uses_the_prior_until_enough_errors() -> None:
    dev = JointPredictionDeviation(CFG, step_s=T_S)
    np.testing.assert_allclose(dev.std()[0], 0.0)
    np.testing.assert_allclose(dev.std()[1:], 0.02)
    for _ in range(4):
        dev.add_error(1, np.full(6, 0.1))
    np.testing.assert_allclose(dev.std()[1], 0.02)  # 4 < min_error_samples
    dev.add_error(1, np.full(6, 0.1))
    np.testing.assert_allclose(dev.std()[1], 0.1)
    np.testing.assert_allclose(dev.std()[2:], 0.02)


@pytest.mark.parametrize("sigma", [0.005, 0.05])
def test_joint_deviation_converges_to_the_noise_sigma(sigma: float) -> None:
    """Predictions are the truth, the measurement is truth + N(0, σ): d'_i → σ at every step."""
    rng = np.random.default_rng(11)
    dev = JointPredictionDeviation(CFG, step_s=T_S, max_error_samples=2000)
    k = CFG.horizon_steps
    n = 1500
    t = np.arange(n) * T_S
    truth = np.stack([np.sin(0.3 * t + j) for j in range(6)], axis=1)  # (n, 6) [rad]
    measured = truth + rng.normal(0.0, sigma, truth.shape)
    for c in range(n):
        dev.observe(t[: c + 1][-3:], measured[: c + 1][-3:])
        future = np.clip(np.arange(c, c + k + 1), 0, n - 1)
        dev.record(t[c], truth[future])
    std = dev.std()
    np.testing.assert_allclose(std[1:], sigma, rtol=0.08)
    assert dev.error_counts()[1] >= 1000


def test_matching_by_time_interpolates_faster_samples() -> None:
    """Predictions every T_s, joints measured every 18 ms: a linear ramp predicted exactly scores ~0 error."""
    dev = JointPredictionDeviation(CFG, step_s=T_S)
    rate = np.linspace(-0.5, 0.5, 6)  # [rad/s]
    t_fast = np.arange(0.0, 20 * T_S, 0.018)
    q_fast = t_fast[:, None] * rate
    for c in range(15):
        t0 = c * T_S
        dev.record(t0, (t0 + np.arange(CFG.horizon_steps + 1) * T_S)[:, None] * rate)
        seen = t_fast <= t0 + 1e-12
        dev.observe(t_fast[seen][-10:], q_fast[seen][-10:])
    assert dev.error_counts()[1:].min() >= CFG.min_error_samples
    np.testing.assert_allclose(dev.std()[1:], 0.0, atol=1e-12)


def test_each_predicted_point_is_scored_once() -> None:
    dev = JointPredictionDeviation(CFG, step_s=T_S)
    dev.record(0.0, np.zeros((CFG.horizon_steps + 1, 6)))
    t = np.arange(6) * T_S
    assert dev.observe(t, np.ones((6, 6))) == CFG.horizon_steps
    assert dev.observe(t, np.ones((6, 6))) == 0  # the same samples again add nothing
    np.testing.assert_array_equal(dev.error_counts(), [0, 1, 1, 1, 1])


def test_no_ik_rows_are_never_scored() -> None:
    dev = JointPredictionDeviation(CFG, step_s=T_S)
    predicted = np.zeros((CFG.horizon_steps + 1, 6))
    predicted[2] = np.nan  # no IK at step 2
    dev.record(0.0, predicted)
    dev.observe(np.arange(6) * T_S, np.ones((6, 6)))
    np.testing.assert_array_equal(dev.error_counts(), [0, 1, 0, 1, 1])


def test_bad_input_is_refused_and_changes_nothing() -> None:
    dev = JointPredictionDeviation(CFG, step_s=T_S)
    dev.record(1.0, np.zeros((CFG.horizon_steps + 1, 6)))
    with pytest.raises(DeviationInputError, match="backwards"):
        dev.record(0.5, np.zeros((CFG.horizon_steps + 1, 6)))
    with pytest.raises(DeviationInputError, match="must be"):
        dev.record(2.0, np.zeros((3, 6)))
    with pytest.raises(DeviationInputError, match="increasing"):
        dev.observe(np.array([1.0, 1.0]), np.zeros((2, 6)))
    with pytest.raises(DeviationInputError):
        dev.add_error(0, np.zeros(6))
    assert dev.error_counts().sum() == 0


def test_cartesian_orientation_error_is_the_body_rotation_vector() -> None:
    dev = CartesianPredictionDeviation(CFG, step_s=T_S)
    k = CFG.horizon_steps
    q0 = quat_exp(np.array([0.3, -0.2, 0.5]))
    # predicted: no rotation; actual: a rotation of 0.1 rad about the body z axis at every step
    pred = np.tile(np.r_[0.0, 0.0, 0.0, q0], (k + 1, 1))
    actual_q = quat_multiply(q0, quat_exp(np.array([0.0, 0.0, 0.1])))
    for c in range(10):
        dev.record(c * T_S, pred)
    t = np.arange(15) * T_S
    actual = np.tile(np.r_[0.0, 0.01, 0.0, actual_q], (t.size, 1))
    dev.observe(t, actual)
    std = dev.std()
    np.testing.assert_allclose(std[1:, :3], np.tile([0.0, 0.01, 0.0], (k, 1)), atol=1e-12)
    np.testing.assert_allclose(std[1:, 3:], np.tile([0.0, 0.0, 0.1], (k, 1)), atol=1e-9)


def test_cartesian_prior_has_position_and_orientation_parts() -> None:
    dev = CartesianPredictionDeviation(CFG, step_s=T_S, floor_std=1e-4)
    std = dev.std()
    assert std.shape == (CFG.horizon_steps + 1, 6)
    np.testing.assert_allclose(std[0], 1e-4)
    np.testing.assert_allclose(std[1:, :3], CFG.prior_position_std)
    np.testing.assert_allclose(std[1:, 3:], CFG.prior_orientation_std)
