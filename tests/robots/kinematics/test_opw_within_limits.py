"""The selection cycle's fused IK (``opw_inverse_kinematics_within_limits``: FK check only on the branches
within the limits) equals the plain composition ``solutions_within_limits(opw_inverse_kinematics(...))``."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import robots.kinematics.opw_inverse_kinematics as opw_module
from robots.kinematics.opw_inverse_kinematics import (
    RX60_OPW,
    forward_kinematics_opw,
    opw_inverse_kinematics,
    opw_inverse_kinematics_within_limits,
    solutions_within_limits,
)

Q_LOWER = np.radians([-160.0, -127.5, -134.5, -270.0, -109.5, -270.0])
Q_UPPER = np.radians([160.0, 127.5, 134.5, 270.0, 120.5, 270.0])


def _assert_same(T: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
    plain = solutions_within_limits(opw_inverse_kinematics(T, RX60_OPW, validate=False), lower, upper)
    fused = opw_inverse_kinematics_within_limits(T, RX60_OPW, lower, upper)
    np.testing.assert_array_equal(fused.valid, plain.valid)
    np.testing.assert_array_equal(fused.q, plain.q)  # NaN where invalid, in both


def _poses(q: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """FK of q (n, 6), each pose moved by noise (n, 6) (translation [m], rotation vector [rad])."""
    T = forward_kinematics_opw(q, RX60_OPW)
    for i in range(T.shape[0]):
        T[i, :3, 3] += noise[i, :3]
        T[i, :3, :3] = T[i, :3, :3] @ pin.exp3(noise[i, 3:])
    return T


@settings(max_examples=40, deadline=None)
@given(
    arrays(np.float64, (24, 6), elements=st.floats(-4.8, 4.8)),
    arrays(np.float64, (24, 6), elements=st.floats(-0.3, 0.3)),
    st.floats(0.2, 1.0),
)
def test_fused_ik_equals_limits_after_the_full_ik(q: np.ndarray, noise: np.ndarray, shrink: float) -> None:
    """Reachable and unreachable poses (FK of any joints, moved up to 0.3 m / 0.3 rad), limits narrowed so
    that most branches fall outside: the same branches, the same joints, bit for bit."""
    _assert_same(_poses(q, noise), shrink * Q_LOWER, shrink * Q_UPPER)


@settings(max_examples=40, deadline=None)
@given(
    arrays(np.float64, (16, 6), elements=st.floats(-2.0, 2.0)),
    st.floats(-1e-9, 1e-9),
    st.sampled_from([0.0, 1e-13, 1e-11, 1e-9]),
)
def test_fused_ik_equals_the_plain_ik_at_the_workspace_border(q: np.ndarray, dq5: float, out_m: float) -> None:
    """A stretched elbow (q3 = 0) at the wrist singularity (q5 ≈ 0), pushed outward by up to 1 nm: the
    clipped branches that only the FK check can decide."""
    q = q.copy()
    q[:, 2] = 0.0
    q[:, 4] = dq5
    T = forward_kinematics_opw(q, RX60_OPW)
    radial = T[:, :3, 3] - np.array([0.0, 0.0, 0.341])
    T[:, :3, 3] += out_m * radial / np.linalg.norm(radial, axis=1, keepdims=True)
    _assert_same(T, Q_LOWER, Q_UPPER)


def test_fused_ik_of_no_pose_and_of_a_far_pose() -> None:
    _assert_same(np.zeros((0, 4, 4)), Q_LOWER, Q_UPPER)
    T = np.eye(4)
    T[:3, 3] = (2.0, 0.0, 0.3)
    fused = opw_inverse_kinematics_within_limits(T[None], RX60_OPW, Q_LOWER, Q_UPPER)
    assert not fused.valid.any()
    assert np.isnan(fused.q).all()


def test_fused_ik_drops_the_branches_that_fail_the_fk_check(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the FK tolerance at 1e-16 (rounding alone fails it) many real, within-limit branches are rejected
    by the check: the fused IK rejects the same ones (NaN joints, invalid)."""
    rng = np.random.default_rng(3)
    T = forward_kinematics_opw(rng.uniform(-2.0, 2.0, size=(64, 6)), RX60_OPW)
    lenient = opw_inverse_kinematics_within_limits(T, RX60_OPW, Q_LOWER, Q_UPPER)
    monkeypatch.setattr(opw_module, "RESIDUAL_TOLERANCE", 1e-16)
    strict = opw_inverse_kinematics_within_limits(T, RX60_OPW, Q_LOWER, Q_UPPER)
    assert 0 < strict.valid.sum() < lenient.valid.sum()
    assert np.isnan(strict.q[~strict.valid]).all()
    _assert_same(T, Q_LOWER, Q_UPPER)
