"""Joint stepping: never above v_max·T_c, on the straight joint line, arrives in the predicted steps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robots.planning.joint_motion import joint_path_steps, joint_path_time, joint_step, within_speed_limits

V_MAX = np.radians([287.0, 287.0, 319.0, 410.0, 320.0, 700.0])  # RX60 nominal [rad/s]
T_C = 0.018

joints = arrays(np.float64, 6, elements=st.floats(-3.0, 3.0, allow_nan=False))


@settings(max_examples=200, deadline=None)
@given(q0=joints, q1=joints)
def test_step_never_exceeds_speed_and_stays_on_the_line(q0: np.ndarray, q1: np.ndarray) -> None:
    q = joint_step(q0, q1, V_MAX, T_C)
    assert np.all(np.abs(q - q0) <= V_MAX * T_C + 1e-12)
    # on the straight line: q − q0 = s·(q1 − q0) with one s ∈ [0, 1] for every joint
    d = q1 - q0
    moving = np.abs(d) > 1e-9
    if moving.any():
        s = (q - q0)[moving] / d[moving]
        assert np.all(s >= -1e-9)
        assert np.all(s <= 1.0 + 1e-9)
        assert np.ptp(s) < 1e-6


@settings(max_examples=100, deadline=None)
@given(q0=joints, q1=joints)
def test_repeated_steps_arrive_in_the_predicted_number_of_periods(q0: np.ndarray, q1: np.ndarray) -> None:
    n = joint_path_steps(q0, q1, V_MAX, T_C)
    q = q0.copy()
    for _ in range(n):
        q = joint_step(q, q1, V_MAX, T_C)
    np.testing.assert_allclose(q, q1, atol=1e-9)
    assert joint_path_time(q0, q1, V_MAX) <= n * T_C + 1e-9


def test_goal_within_reach_is_returned_exactly() -> None:
    q0 = np.zeros(6)
    q1 = V_MAX * T_C * 0.5
    np.testing.assert_array_equal(joint_step(q0, q1, V_MAX, T_C), q1)


def test_slowest_joint_sets_the_time_and_others_are_synchronised() -> None:
    q0 = np.zeros(6)
    q1 = np.array([1.0, 0.1, 0.0, 0.0, 0.0, 0.0])
    assert joint_path_time(q0, q1, V_MAX) == pytest.approx(1.0 / V_MAX[0])
    q = joint_step(q0, q1, V_MAX, T_C)
    assert q[0] == pytest.approx(V_MAX[0] * T_C)
    assert q[1] == pytest.approx(0.1 * V_MAX[0] * T_C)


def test_batched_path_time() -> None:
    q0 = np.zeros((3, 6))
    q1 = np.eye(6)[:3]
    np.testing.assert_allclose(joint_path_time(q0, q1, V_MAX), 1.0 / V_MAX[:3])


def test_bad_speeds_and_period_are_errors() -> None:
    with pytest.raises(ValueError, match="v_max"):
        joint_step(np.zeros(6), np.ones(6), np.zeros(6), T_C)
    with pytest.raises(ValueError, match="dt_s"):
        joint_step(np.zeros(6), np.ones(6), V_MAX, 0.0)


def test_within_speed_limits() -> None:
    q0 = np.zeros(6)
    assert within_speed_limits(q0, V_MAX * T_C, V_MAX, T_C)
    assert not within_speed_limits(q0, V_MAX * T_C * 1.01, V_MAX, T_C)
