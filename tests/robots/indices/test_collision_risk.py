"""§III-D, Eqs. (9)–(10): impact times, availability, collision risk, transfer time."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from config.schema import CollisionConfig, GripperConfig
from robots.indices.collision_risk import link_impact_times
from robots.indices.index_errors import IndexInputError
from tests.reference.collision_risk_reference import (
    availability,
    collision_risk,
    estimate_transfer_time,
    impact_time,
    transfer_time,
)

T_S = 0.144
T_MAX = 5.0


def test_impact_time_of_an_approaching_link() -> None:
    # 0.10 m away, 0.01 m closer each T_s: v = 0.0694 m/s, t = 1.44 s
    t = link_impact_times(np.array([0.10, 0.3]), np.array([0.09, 0.3]), T_s=T_S, T_max=T_MAX)
    assert t[0] == pytest.approx(0.10 / (0.01 / T_S))
    assert t[1] == T_MAX  # not approaching
    assert impact_time(np.array([0.10, 0.3]), np.array([0.09, 0.3]), T_s=T_S, T_max=T_MAX) == pytest.approx(1.44)


def test_no_approach_gives_t_max_and_receding_too() -> None:
    d = np.array([[0.2, 0.05, 0.4]])
    assert impact_time(d, d, T_s=T_S, T_max=T_MAX)[0] == T_MAX
    assert impact_time(d, d + 0.01, T_s=T_S, T_max=T_MAX)[0] == T_MAX


def test_slow_approach_is_capped_at_t_max() -> None:
    assert impact_time(np.array([1.0]), np.array([0.9999]), T_s=T_S, T_max=T_MAX) == T_MAX


def test_contact_gives_zero() -> None:
    assert impact_time(np.array([0.0, 0.5]), np.array([0.0, 0.5]), T_s=T_S, T_max=T_MAX) == 0.0
    assert impact_time(np.array([-0.01, 0.5]), np.array([0.02, 0.5]), T_s=T_S, T_max=T_MAX) == 0.0


def test_collision_risk_falls_as_the_arm_approaches() -> None:
    # robot 0 closes in on an obstacle at 0.01 m per T_s; robot 1 stays clear
    cr0 = []
    for d in [0.20, 0.15, 0.10, 0.05, 0.02, 0.0]:
        t = impact_time(
            np.array([[d, 0.5], [0.3, 0.4]]), np.array([[d - 0.01, 0.5], [0.3, 0.4]]), T_s=T_S, T_max=T_MAX
        )
        cr = collision_risk(t)
        assert cr[1] == 1.0
        cr0.append(float(cr[0]))
    assert all(a > b for a, b in itertools.pairwise(cr0))
    assert cr0[-1] == 0.0
    assert all(0.0 <= c <= 1.0 for c in cr0)


def test_collision_risk_all_zero_is_zero() -> None:
    np.testing.assert_array_equal(collision_risk(np.zeros(2)), [0.0, 0.0])


def test_availability_negative_when_transfer_exceeds_impact_time() -> None:
    av = availability(np.array([0.0, 1.0, 3.0]), 2.0, is_active=np.array([True, False, False]))
    np.testing.assert_allclose(av, [1.0, 0.5, -0.5])
    # active robot in contact: nobody can take over in time
    np.testing.assert_allclose(availability(np.array([1.0, 0.0]), 0.0), [-1.0, 1.0])


def test_estimate_transfer_time_by_hand() -> None:
    v_max = np.array([1.0, 1.0, 2.0, 2.0, 4.0, 4.0])
    q_from = np.zeros(6)
    q_pre = np.array([0.5, -0.2, 1.5, 0.0, 0.0, 2.0])  # slowest: J3 1.5/2 = 0.75 s (J1 0.5 s, J6 0.5 s)
    q_grasp = q_pre + np.array([0.0, 0.1, 0.0, 0.0, -0.8, 0.0])  # J2 0.1 s, J5 0.2 s → 0.2 s
    t = estimate_transfer_time(
        q_from, q_pre, q_grasp, v_max, gripper_close_s=0.25, gripper_open_s=0.2, overhead_s=0.3
    )
    assert t == pytest.approx(0.75 + 0.2 + 0.25 + 0.2 + 0.3)


def test_transfer_time_uses_the_papers_constant_when_configured() -> None:
    q = np.zeros(6)
    q2 = np.full(6, 1.0)
    v = np.full(6, 1.0)
    g = GripperConfig.model_validate({})
    assert (
        transfer_time(q, q2, q2, v, collision=CollisionConfig.model_validate({"t_transf_s": 1.5}), gripper=g)
        == 1.5
    )
    est = transfer_time(q, q2, q2, v, collision=CollisionConfig.model_validate({}), gripper=g)
    assert est == pytest.approx(
        1.0 + g.close_time_s + g.open_time_s + CollisionConfig.model_validate({}).t_transf_overhead_s
    )


def test_bad_input_is_refused() -> None:
    with pytest.raises(IndexInputError, match="shape"):
        impact_time(np.zeros(3), np.zeros(2), T_s=T_S, T_max=T_MAX)
    with pytest.raises(IndexInputError, match="NaN"):
        impact_time(np.array([np.nan]), np.zeros(1), T_s=T_S, T_max=T_MAX)
    with pytest.raises(IndexInputError, match="v_max"):
        estimate_transfer_time(
            np.zeros(6),
            np.zeros(6),
            np.zeros(6),
            np.zeros(6),
            gripper_close_s=0.1,
            gripper_open_s=0.1,
            overhead_s=0,
        )
