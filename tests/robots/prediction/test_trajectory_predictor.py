"""§III-A predictor on synthetic operator trajectories sampled at T_s = 0.144 s (as the service samples)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from config.schema import PredictionConfig
from robots.geometry.se3 import quat_angle_between, quat_exp, quat_multiply, quat_normalize
from robots.prediction.trajectory_predictor import TrajectoryInputError, TrajectoryPredictor
from robots.selection.selection_result import OperatorTrajectory

T_S = 0.144
CFG = PredictionConfig(horizon_steps=5, window_min=4, window_max=20, window_gain=2.0, deviation_floor_fraction=0.0)
"""The learnt deviations as the plain running RMS (the floor: test_prediction_deviation.py)."""


def _traj(t: np.ndarray, p: np.ndarray, q: np.ndarray | None = None) -> OperatorTrajectory:
    if q is None:
        q = np.tile([1.0, 0.0, 0.0, 0.0], (t.size, 1))
    return OperatorTrajectory(times_s=t, positions=p, orientations_wxyz=q)


def _quadratic(t: np.ndarray, c0: np.ndarray, c1: np.ndarray, c2: np.ndarray) -> np.ndarray:
    return c0 + t[:, None] * c1 + t[:, None] ** 2 * c2


@settings(max_examples=40, deadline=None)
@given(
    c0=arrays(np.float64, 3, elements=st.floats(-1.0, 1.0)),
    c1=arrays(np.float64, 3, elements=st.floats(-0.3, 0.3)),
    c2=arrays(np.float64, 3, elements=st.floats(-2.0, 2.0)),
    n=st.integers(3, 30),
)
def test_quadratic_position_paths_are_predicted_exactly(
    c0: np.ndarray, c1: np.ndarray, c2: np.ndarray, n: int
) -> None:
    t = 10.0 + np.arange(n) * T_S
    pred = TrajectoryPredictor(CFG, selection_period_s=T_S).predict(_traj(t, _quadratic(t, c0, c1, c2)))
    truth = _quadratic(pred.times_s, c0, c1, c2)
    np.testing.assert_allclose(pred.positions, truth, atol=1e-8)
    np.testing.assert_allclose(pred.times_s, t[-1] + np.arange(6) * T_S)
    assert pred.acceleration == pytest.approx(float(np.linalg.norm(2.0 * c2)), abs=1e-6)
    assert CFG.window_min <= pred.window <= CFG.window_max or pred.window == n


def _body_rotation(t: np.ndarray, q0: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """q(t) = q0 ⊗ exp(t·ω), ω constant in the body frame."""
    return quat_multiply(q0, quat_exp(t[:, None] * omega))


@settings(max_examples=40, deadline=None)
@given(
    q0=arrays(np.float64, 4, elements=st.floats(-1.0, 1.0)).filter(lambda v: np.linalg.norm(v) > 0.1),
    omega=arrays(np.float64, 3, elements=st.floats(-3.0, 3.0)),
    n=st.integers(2, 10),
)
def test_constant_angular_velocity_orientation_is_predicted_exactly(
    q0: np.ndarray, omega: np.ndarray, n: int
) -> None:
    q0 = quat_normalize(q0)
    t = np.arange(n) * T_S
    q = _body_rotation(t, q0, omega)
    p = np.zeros((n, 3))
    pred = TrajectoryPredictor(CFG, selection_period_s=T_S).predict(_traj(t, p, q))
    truth = _body_rotation(pred.times_s, q0, omega)
    np.testing.assert_allclose(quat_angle_between(pred.orientations_wxyz, truth), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(pred.orientations_wxyz, axis=1), 1.0)


def _circle(t: np.ndarray, *, radius: float, omega: float) -> np.ndarray:
    return np.stack([radius * np.cos(omega * t), radius * np.sin(omega * t), 0.3 + 0 * t], axis=1)


def test_circular_path_error_grows_with_the_horizon_step() -> None:
    radius, omega = 0.2, 1.5  # 0.3 m/s, centripetal 0.45 m/s²
    predictor = TrajectoryPredictor(CFG, selection_period_s=T_S)
    errors = []
    for end in range(20, 80):
        t = np.arange(end) * T_S
        pred = predictor.predict(_traj(t[-30:], _circle(t[-30:], radius=radius, omega=omega)), learn=False)
        truth = _circle(pred.times_s, radius=radius, omega=omega)
        errors.append(np.linalg.norm(pred.positions - truth, axis=1))
    mean_err = np.mean(errors, axis=0)  # (k+1,)
    assert mean_err[0] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(mean_err) > 0.0), mean_err
    assert mean_err[1] < 0.01  # one step ahead is close (< 1 cm) ...
    assert mean_err[-1] > 5 * mean_err[1]  # ... and the far end much less so


def test_window_grows_when_acceleration_is_low_and_shrinks_when_high() -> None:
    rng = np.random.default_rng(0)
    n = 40
    t = np.arange(n) * T_S
    noise = rng.normal(0.0, 0.0005, (n, 3))  # 0.5 mm sensor/hand noise
    line = np.stack([0.05 * t, 0.02 * t, 0.3 + 0 * t], axis=1) + noise
    sharp = _circle(t, radius=0.1, omega=4.0) + noise  # 1.6 m/s² centripetal
    predictor = TrajectoryPredictor(CFG, selection_period_s=T_S)
    n_line = predictor.predict(_traj(t, line), learn=False).window
    n_sharp = predictor.predict(_traj(t, sharp), learn=False).window
    assert n_sharp == CFG.window_min
    assert n_line > 2 * n_sharp
    # and smoothly in between: a gentler curve gets a window in between
    gentle = _circle(t, radius=0.4, omega=0.8) + noise  # 0.26 m/s²
    n_gentle = predictor.predict(_traj(t, gentle), learn=False).window
    assert n_sharp <= n_gentle <= n_line
    assert predictor.predict(_traj(t, gentle), learn=False).acceleration == pytest.approx(0.256, rel=0.3)


def test_window_formula() -> None:
    predictor = TrajectoryPredictor(CFG, selection_period_s=T_S, epsilon=1e-3)
    t = np.arange(12) * T_S
    for a in (0.0, 0.1, 0.25, 1.0, 10.0):
        p = np.stack([0.5 * a * t**2, 0 * t, 0 * t], axis=1)
        expected = int(np.clip(round(2.0 / (a + 1e-3)), 4, 20))
        assert predictor.window_size(t, p) == expected


def test_fewer_than_three_samples() -> None:
    predictor = TrajectoryPredictor(CFG, selection_period_s=T_S)
    q1 = quat_exp(np.array([0.0, 0.0, 0.1]))
    one = predictor.predict(_traj(np.array([1.0]), np.array([[0.1, 0.2, 0.3]]), q1[None, :]), learn=False)
    np.testing.assert_allclose(one.positions, np.tile([0.1, 0.2, 0.3], (6, 1)))
    np.testing.assert_allclose(quat_angle_between(one.orientations_wxyz, q1), 0.0, atol=1e-9)
    assert one.acceleration == 0.0
    assert one.window == 1
    t2 = np.array([1.0, 1.0 + T_S])
    p2 = np.array([[0.0, 0.0, 0.3], [0.01, 0.0, 0.3]])  # 0.01 m per step along x
    two = predictor.predict(_traj(t2, p2), learn=False)
    np.testing.assert_allclose(two.positions[:, 0], 0.01 * np.arange(1, 7), atol=1e-12)
    assert two.window == 2


@pytest.mark.parametrize(
    ("times", "positions", "orientations", "match"),
    [
        (np.array([0.0, 0.1, 0.1]), np.zeros((3, 3)), None, "increasing"),
        (np.arange(3.0), np.zeros((3, 2)), None, "expected"),
        (np.arange(3.0), np.full((3, 3), np.nan), None, "non-finite"),
        (np.arange(3.0), np.zeros((3, 3)), np.tile([2.0, 0.0, 0.0, 0.0], (3, 1)), "unit"),
        (np.zeros(0), np.zeros((0, 3)), np.zeros((0, 4)), "empty"),
    ],
)
def test_bad_trajectories_are_refused_and_learn_nothing(
    times: np.ndarray, positions: np.ndarray, orientations: np.ndarray | None, match: str
) -> None:
    predictor = TrajectoryPredictor(CFG, selection_period_s=T_S)
    if orientations is None:
        orientations = np.tile([1.0, 0.0, 0.0, 0.0], (times.size, 1))
    with pytest.raises(TrajectoryInputError, match=match):
        predictor.predict(OperatorTrajectory(times, positions, orientations))
    assert predictor.deviation.error_counts().sum() == 0


def _run_service(
    positions_at: object, *, n_cycles: int, predictor: TrajectoryPredictor, history: int = 25
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Feed the predictor one new sample per T_s with a sliding window, like the service does."""
    assert callable(positions_at)
    out = []
    for end in range(3, n_cycles):
        t = np.arange(max(0, end - history), end) * T_S
        pred = predictor.predict(_traj(t, positions_at(t)))
        out.append((pred.times_s, pred.positions))
    return out


def test_learnt_deviation_starts_at_the_prior_and_converges_to_the_observed_error() -> None:
    rng = np.random.default_rng(7)
    sigma = 0.002  # [m] noise on a constant-velocity path
    n_cycles = 400
    t_all = np.arange(n_cycles) * T_S
    p_all = np.stack([0.05 * t_all, -0.03 * t_all, 0.3 + 0 * t_all], axis=1) + rng.normal(0, sigma, (n_cycles, 3))

    def positions_at(t: np.ndarray) -> np.ndarray:
        return p_all[np.rint(t / T_S).astype(int)]

    predictor = TrajectoryPredictor(CFG, selection_period_s=T_S)
    first = predictor.predict(_traj(t_all[:3], p_all[:3]))
    np.testing.assert_allclose(first.std[1:, :3], CFG.prior_position_std)
    np.testing.assert_allclose(first.std[1:, 3:], CFG.prior_orientation_std)
    np.testing.assert_allclose(first.std[0], 0.0)
    predictions = _run_service(positions_at, n_cycles=n_cycles, predictor=predictor)
    std = predictor.deviation.std()
    # the same statistic computed by hand: prediction made i steps ago vs the sample at its time
    for i in range(1, CFG.horizon_steps + 1):
        errs = []
        for times, pos in predictions:
            j = int(np.rint(times[i] / T_S))
            if j < n_cycles - 1:  # the last sample is never observed by the loop
                errs.append(p_all[j] - pos[i])
        rms = np.sqrt(np.mean(np.square(errs[-200:]), axis=0))
        np.testing.assert_allclose(std[i, :3], rms, rtol=0.05)
        # the error includes the new sample's own noise: at least σ
        assert np.all(std[i, :3] > 0.9 * sigma)
    # one step ahead the error is a few σ (the short, noise-driven window extrapolates the noise further out)
    assert np.all(std[1, :3] < 3 * sigma)
    assert np.all(np.diff(std[1:, 0]) > 0.0), "the far steps are less certain"
    # the orientation never changed: its learnt deviation is ~0 (the prior is gone)
    assert np.all(std[1:, 3:] < 1e-9)


def test_faster_operator_sampling_is_matched_by_time() -> None:
    """Operator sampled every 50 ms (not a divisor of T_s): an exactly predictable path learns d_i ≈ 0."""
    c0, c1, c2 = np.array([0.1, 0.0, 0.3]), np.array([0.05, -0.02, 0.0]), np.array([0.1, 0.0, -0.05])
    q0, omega = quat_exp(np.array([0.2, 0.1, -0.3])), np.array([0.0, 0.4, 0.8])
    predictor = TrajectoryPredictor(CFG, selection_period_s=T_S)
    t_all = np.arange(0.0, 12.0, 0.05)
    for end in range(3, t_all.size, 3):  # a cycle every 150 ms
        t = t_all[max(0, end - 40) : end]
        predictor.predict(_traj(t, _quadratic(t, c0, c1, c2), _body_rotation(t, q0, omega)))
    assert predictor.deviation.error_counts()[1:].min() >= CFG.min_error_samples
    std = predictor.deviation.std()
    # linear interpolation of a quadratic between 50 ms samples errs by ≤ c2·(0.025 s)² ≈ 6e-5 m
    assert np.all(std[1:, :3] < 1e-4)
    np.testing.assert_allclose(std[1:, 3:], 0.0, atol=1e-9)  # geodesic interpolation is exact here
