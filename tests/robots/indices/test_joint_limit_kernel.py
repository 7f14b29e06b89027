"""Eqs. (1)–(2)'s compiled batch equals the numpy reference (joint_limit_evaluation, horizon_weights)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.indices.joint_limit_index import (
    JointLimitInputError,
    horizon_weights,
    joint_limit_evaluation,
    weighted_joint_limit_index_batch,
)

LO = np.array([-2.8, -2.2, -0.8, -3.1, -1.9, -3.1])
UP = np.array([2.8, 2.2, 3.9, 3.1, 2.1, 3.1])


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    lead=st.sampled_from([(), (1,), (7,), (2, 3)]),
    K=st.integers(1, 8),
    b=st.floats(1.0, 8.0),
    dp_scale=st.sampled_from([0.0, 0.05, 3.5]),  # 3.5 rad empties some tightened ranges
)
def test_batch_equals_the_numpy_equations(
    seed: int, lead: tuple[int, ...], K: int, b: float, dp_scale: float
) -> None:
    rng = np.random.default_rng(seed)
    th = rng.uniform(LO - 0.3, UP + 0.3, size=(*lead, K, 6))  # some points beyond a limit
    th[rng.random((*lead, K)) < 0.2] = np.nan  # no IK at some points
    dp = rng.uniform(0.0, 1.0, size=(K, 6)) * dp_scale
    J_bar, RJ = weighted_joint_limit_index_batch(th, LO, UP, dp, b=b)
    J = joint_limit_evaluation(th, LO + dp, UP - dp, b=b)
    J = np.where(np.any(np.isnan(th), axis=-1, keepdims=True), 0.0, J)
    w = horizon_weights(K)
    expected = np.einsum("t,...tj->...j", w, J) / np.sum(w)
    assert J_bar.shape == (*lead, 6)
    assert RJ.shape == lead
    np.testing.assert_allclose(J_bar, expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(RJ, np.prod(expected, axis=-1), rtol=1e-12, atol=1e-15)
    assert np.all((J_bar >= 0.0) & (J_bar <= 1.0))


def test_read_only_and_broadcast_inputs_give_the_same_numbers() -> None:
    rng = np.random.default_rng(3)
    th = rng.uniform(LO, UP, size=(4, 6, 6))
    dp = np.full((6, 6), 0.02)
    J_bar, RJ = weighted_joint_limit_index_batch(th, LO, UP, dp, b=2.0)
    th_ro = th.copy()
    th_ro.setflags(write=False)
    J_bar_ro, RJ_ro = weighted_joint_limit_index_batch(th_ro, LO, UP, np.broadcast_to(dp, th.shape), b=2.0)
    np.testing.assert_array_equal(J_bar, J_bar_ro)
    np.testing.assert_array_equal(RJ, RJ_ro)


def test_bad_deviations_and_limits_are_refused() -> None:
    th = np.zeros((2, 3, 6))
    dp = np.full((3, 6), 0.01)
    for bad in (np.nan, -0.01, np.inf):
        d = dp.copy()
        d[1, 2] = bad
        with pytest.raises(JointLimitInputError, match="d_prime"):
            weighted_joint_limit_index_batch(th, LO, UP, d, b=2.0)
    up = UP.copy()
    up[3] = np.inf
    with pytest.raises(JointLimitInputError, match="limits must be finite"):
        weighted_joint_limit_index_batch(th, LO, up, dp, b=2.0)
