"""§III-B joint-limit index: Eq. (1) hand values, shape (Fig. 4), tightened limits, Eq. (2), RJ, batching."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robots.indices.joint_limit_index import (
    JointLimitInputError,
    joint_distance,
    joint_limit_evaluation,
    weighted_joint_limit_index,
    weighted_joint_limit_index_batch,
)

# the paper's joint-limit table (rad), EQUATIONS.md §B
LOWER = np.array([-2.8, -2.2, -0.8, -3.1, -1.9, -3.1])
UPPER = np.array([2.8, 2.2, 3.9, 3.1, 2.1, 3.1])


def test_distance_is_one_mid_range_and_zero_at_limits() -> None:
    mid = 0.5 * (LOWER + UPPER)
    np.testing.assert_allclose(joint_distance(mid, LOWER, UPPER), 1.0)
    np.testing.assert_allclose(joint_distance(LOWER, LOWER, UPPER), 0.0)
    np.testing.assert_allclose(joint_distance(UPPER, LOWER, UPPER), 0.0)
    # a quarter of the way from the lower limit: dist = 2·(span/4)/span = 0.5
    np.testing.assert_allclose(joint_distance(LOWER + 0.25 * (UPPER - LOWER), LOWER, UPPER), 0.5)


@pytest.mark.parametrize("b", [1.0, 2.0, 4.0, 8.0])
def test_eq1_hand_values(b: float) -> None:
    lo, up = -1.0, 1.0
    # dist = 0.5 at θ = ±0.5 → ((1 − cos(π/2))/2)^(1/b) = 0.5^(1/b)
    assert joint_limit_evaluation(0.5, lo, up, b=b) == pytest.approx(0.5 ** (1.0 / b))
    assert joint_limit_evaluation(-0.5, lo, up, b=b) == pytest.approx(0.5 ** (1.0 / b))
    # dist = 0.25 at θ = 0.75 → ((1 − cos(π/4))/2)^(1/b)
    expected = ((1.0 - math.cos(math.pi / 4.0)) / 2.0) ** (1.0 / b)
    assert joint_limit_evaluation(0.75, lo, up, b=b) == pytest.approx(expected)
    assert joint_limit_evaluation(0.0, lo, up, b=b) == pytest.approx(1.0)


def test_eq1_is_zero_at_and_beyond_a_limit_and_for_empty_ranges() -> None:
    theta = np.array([-1.0, 1.0, 1.2, -3.0, math.nan])
    np.testing.assert_array_equal(joint_limit_evaluation(theta, -1.0, 1.0, b=4.0), 0.0)
    # empty and inverted ranges
    assert joint_limit_evaluation(0.0, 0.0, 0.0, b=2.0) == 0.0
    assert joint_limit_evaluation(0.0, 0.5, -0.5, b=2.0) == 0.0


def test_eq1_falls_monotonically_toward_a_limit_and_faster_for_small_b() -> None:
    theta = np.linspace(0.0, 1.0, 201)  # mid-range → upper limit
    curves = {b: joint_limit_evaluation(theta, -1.0, 1.0, b=b) for b in (1.0, 2.0, 4.0, 8.0)}
    for J in curves.values():
        assert np.all(np.diff(J) <= 1e-15), "J_eval must not rise while approaching a limit"
        assert J[0] == pytest.approx(1.0)
        assert J[-1] == 0.0
    # Fig. 4: a larger b stays high longer and penalises only near the limit
    inner = slice(1, -1)
    assert np.all(curves[1.0][inner] < curves[2.0][inner])
    assert np.all(curves[2.0][inner] < curves[4.0][inner])
    assert np.all(curves[4.0][inner] < curves[8.0][inner])
    # 80 % of the way to the limit (dist = 0.2), b = 8 still scores 0.75 while b = 1 is already below 0.1
    i = int(0.8 * 200)
    assert curves[8.0][i] > 0.7
    assert curves[1.0][i] < 0.1


def test_b_below_one_is_refused() -> None:
    with pytest.raises(JointLimitInputError, match="b must be"):
        joint_limit_evaluation(0.0, -1.0, 1.0, b=0.5)


def test_tightened_limits_shrink_the_range() -> None:
    # θ sits 0.1 rad inside the upper limit: fine with no deviation, out of range with d' = 0.1
    theta = (UPPER - 0.1)[None, :]
    J_bar0, RJ0 = weighted_joint_limit_index(theta, LOWER, UPPER, np.zeros((1, 6)), b=4.0)
    J_bar1, RJ1 = weighted_joint_limit_index(theta, LOWER, UPPER, np.full((1, 6), 0.1), b=4.0)
    assert RJ0 > 0.0
    assert np.all(J_bar0 > 0.0)
    np.testing.assert_array_equal(J_bar1, 0.0)
    assert RJ1 == 0.0
    # a deviation lowers the score of a point near a limit but never raises it
    J_bar2, _ = weighted_joint_limit_index(theta, LOWER, UPPER, np.full((1, 6), 0.05), b=4.0)
    assert np.all(J_bar2 < J_bar0)
    # the lower side shrinks as well (the paper's printed θ'min − d' would widen it)
    theta_lo = (LOWER + 0.1)[None, :]
    _, RJ_lo = weighted_joint_limit_index(theta_lo, LOWER, UPPER, np.full((1, 6), 0.1), b=4.0)
    assert RJ_lo == 0.0


def test_negative_deviation_is_refused() -> None:
    with pytest.raises(JointLimitInputError, match="d_prime"):
        weighted_joint_limit_index(np.zeros((2, 6)), LOWER, UPPER, np.full((2, 6), -0.01), b=4.0)


def test_eq2_weights_and_rj_product() -> None:
    k1 = 4
    mid = 0.5 * (LOWER + UPPER)
    theta = np.tile(mid, (k1, 1))
    # joint 0 at a limit at t = 1 only: J̄_0 = (w0 + w2 + w3) / Σw with w = 1, 1/2, 1/3, 1/4
    theta[1, 0] = UPPER[0]
    J_bar, RJ = weighted_joint_limit_index(theta, LOWER, UPPER, np.zeros((k1, 6)), b=2.0)
    w = np.array([1.0, 1 / 2, 1 / 3, 1 / 4])
    assert J_bar[0] == pytest.approx((w[0] + w[2] + w[3]) / w.sum())
    np.testing.assert_allclose(J_bar[1:], 1.0)
    assert np.prod(J_bar) == pytest.approx(RJ)
    # the current point (t = 0) weighs more than a far prediction: a limit at t = 0 costs more than at t = 3
    theta_a = np.tile(mid, (k1, 1))
    theta_a[0, 2] = LOWER[2]
    theta_b = np.tile(mid, (k1, 1))
    theta_b[3, 2] = LOWER[2]
    _, RJ_a = weighted_joint_limit_index(theta_a, LOWER, UPPER, np.zeros((k1, 6)), b=2.0)
    _, RJ_b = weighted_joint_limit_index(theta_b, LOWER, UPPER, np.zeros((k1, 6)), b=2.0)
    assert RJ_a < RJ_b


def test_rj_is_the_product_over_joints() -> None:
    # every joint at dist = 0.5 for every point: J̄ = 0.5^(1/b) per joint, RJ = 0.5^(6/b)
    theta = np.tile(LOWER + 0.25 * (UPPER - LOWER), (3, 1))
    J_bar, RJ = weighted_joint_limit_index(theta, LOWER, UPPER, np.zeros((3, 6)), b=4.0)
    np.testing.assert_allclose(J_bar, 0.5**0.25)
    assert pytest.approx(0.5 ** (6 / 4.0)) == float(RJ)


def test_no_ik_point_scores_zero() -> None:
    mid = 0.5 * (LOWER + UPPER)
    theta = np.tile(mid, (3, 1))
    theta[2] = np.nan  # no IK at the last predicted point
    J_bar, RJ = weighted_joint_limit_index(theta, LOWER, UPPER, np.zeros((3, 6)), b=4.0)
    w = np.array([1.0, 1 / 2, 1 / 3])
    np.testing.assert_allclose(J_bar, (w[0] + w[1]) / w.sum())
    assert 0.0 < RJ < 1.0
    # no IK anywhere → 0
    _, RJ_none = weighted_joint_limit_index(np.full((3, 6), np.nan), LOWER, UPPER, np.zeros((3, 6)), b=4.0)
    assert RJ_none == 0.0


def _reference_rj(theta: np.ndarray, dp: np.ndarray, b: float) -> tuple[list[float], float]:
    """Plain per-sample loop with math.cos, straight from EQUATIONS.md §B."""
    n_t, n_j = theta.shape
    w = [1.0 / (t + 1) for t in range(n_t)]
    J_bar = []
    for j in range(n_j):
        acc = 0.0
        for t in range(n_t):
            lo, up = LOWER[j] + dp[t, j], UPPER[j] - dp[t, j]
            th = theta[t, j]
            if any(math.isnan(x) for x in theta[t]) or up <= lo or th <= lo or th >= up:
                J = 0.0
            else:
                dist = 2.0 * min(th - lo, up - th) / (up - lo)
                J = ((1.0 - math.cos(math.pi * dist)) / 2.0) ** (1.0 / b)
            acc += w[t] * J
        J_bar.append(acc / sum(w))
    return J_bar, math.prod(J_bar)


@settings(max_examples=40, deadline=None)
@given(
    theta=arrays(np.float64, (2, 3, 4, 6), elements=st.floats(-4.5, 4.5)),
    dp=arrays(np.float64, (2, 3, 4, 6), elements=st.floats(0.0, 0.5)),
    nan_mask=arrays(np.bool_, (2, 3, 4), elements=st.booleans()),
    b=st.floats(1.0, 10.0),
)
def test_batched_equals_a_plain_loop(theta: np.ndarray, dp: np.ndarray, nan_mask: np.ndarray, b: float) -> None:
    theta = theta.copy()
    theta[nan_mask] = np.nan  # no-IK points
    J_bar, RJ = weighted_joint_limit_index_batch(theta, LOWER, UPPER, dp, b=b)
    assert J_bar.shape == (2, 3, 6)
    assert RJ.shape == (2, 3)
    for r in range(2):
        for g in range(3):
            ref_J, ref_RJ = _reference_rj(theta[r, g], dp[r, g], b)
            np.testing.assert_allclose(J_bar[r, g], ref_J, atol=1e-12)
            assert RJ[r, g] == pytest.approx(ref_RJ, abs=1e-12)
            assert 0.0 <= RJ[r, g] <= 1.0
