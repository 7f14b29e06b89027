"""Eqs. (9)–(10) in plain floats (the evaluator's per-robot form) and the compiled impact and transfer times
equal their numpy references."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from config.schema import CollisionConfig, GripperConfig
from robots.indices.collision_risk import (
    availability_of,
    collision_risk_of,
    link_impact_times,
    transfer_times,
)
from tests.reference.collision_risk_reference import availability, collision_risk, transfer_time

times = st.lists(st.floats(0.0, 10.0), min_size=1, max_size=6)


@settings(max_examples=100, deadline=None)
@given(t_imp=times, others=st.lists(st.floats(0.0, 10.0), max_size=6))
def test_collision_risk_of_equals_collision_risk(t_imp: list[float], others: list[float]) -> None:
    top = max(t_imp + others)
    expected = collision_risk(np.array([*t_imp, top]))[:-1]
    assert collision_risk_of(t_imp, top) == expected.tolist()


@settings(max_examples=100, deadline=None)
@given(
    t_transf=st.lists(st.one_of(st.floats(0.0, 10.0), st.just(float("inf"))), min_size=1, max_size=6),
    t_imp_selected=st.one_of(st.just(0.0), st.floats(0.0, 10.0)),
    is_active=st.booleans(),
)
def test_availability_of_equals_availability(
    t_transf: list[float], t_imp_selected: float, is_active: bool
) -> None:
    t = np.array(t_transf)
    finite = np.isfinite(t)
    av = availability(np.where(finite, t, 0.0), t_imp_selected, is_active=np.full(t.size, is_active))
    expected = np.where(finite, av, -1.0)  # an infinite transfer time: cannot take over (−1)
    assert availability_of(t_transf, t_imp_selected, is_active=is_active) == expected.tolist()


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), shape=st.sampled_from([(5,), (3, 7), (2, 2, 4), (4, 0)]))
def test_link_impact_times_equal_the_numpy_formula(seed: int, shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(seed)
    a = rng.uniform(-0.05, 0.3, size=shape)  # some links inside the margin already
    b = a - rng.uniform(-0.05, 0.1, size=shape)  # approaching, receding, still
    b[..., :1] = a[..., :1]
    T_s, T_max = 0.144, 5.0
    v = (a - b) / T_s
    expected = np.where(a <= 0.0, 0.0, np.minimum(np.where(v > 0.0, a / np.where(v > 0.0, v, 1.0), T_max), T_max))
    got = link_impact_times(a, b, T_s=T_s, T_max=T_max)
    assert got.shape == shape
    np.testing.assert_array_equal(got, expected)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), C=st.integers(1, 6))
def test_transfer_times_equal_the_estimate_of_each_grasp(seed: int, C: int) -> None:
    rng = np.random.default_rng(seed)
    q_from = rng.uniform(-2.0, 2.0, 6)
    q_pre, q_grasp = rng.uniform(-2.0, 2.0, (C, 6)), rng.uniform(-2.0, 2.0, (C, 6))
    v_max = rng.uniform(0.5, 3.0, 6)
    collision, gripper = CollisionConfig(), GripperConfig()
    got = transfer_times(q_from, q_pre, q_grasp, v_max, collision=collision, gripper=gripper)
    for c in range(C):
        assert got[c] == transfer_time(q_from, q_pre[c], q_grasp[c], v_max, collision=collision, gripper=gripper)
