"""The numba OPW kernels give the numbers of the former batched numpy solver (opw_numpy_reference.py).

The transcendental functions differ in the last bit (libm against numpy's SIMD loops), so joints are compared
to 1e-12 (wrapped differences) and every decision exactly: which branches are real, within limits, pass the
FK check, and which one is nearest. At the wrist singularity only q4 + q6 is defined: there the kernel's
joints must reach the same pose on the same branches.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robots.kinematics.opw_inverse_kinematics import (
    forward_kinematics_opw,
    nearest_solution_unchecked,
    opw_inverse_kinematics,
    opw_inverse_kinematics_within_limits,
    solutions_within_limits,
)
from robots.kinematics.opw_parameters import RX60_OPW, OpwParameters
from tests.robots.kinematics import opw_numpy_reference as ref

Q_LOWER = np.radians([-160.0, -127.5, -134.5, -270.0, -109.5, -270.0])
Q_UPPER = np.radians([160.0, 127.5, 134.5, 270.0, 120.5, 270.0])


def _wrapped_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a − b| modulo 2π [rad] (NaN where either is NaN)."""
    d = np.abs(a - b) % (2.0 * math.pi)
    return np.minimum(d, 2.0 * math.pi - d)


def _poses(q: np.ndarray, noise: np.ndarray, params: OpwParameters = RX60_OPW) -> np.ndarray:
    """FK of q (n, 6), each pose moved by noise (n, 6) (translation [m], rotation vector [rad])."""
    T = forward_kinematics_opw(q, params)
    for i in range(T.shape[0]):
        T[i, :3, 3] += noise[i, :3]
        T[i, :3, :3] = T[i, :3, :3] @ pin.exp3(noise[i, 3:])
    return T


def _regular_wrist(q: np.ndarray) -> np.ndarray:
    """(n,) rows of q (n, 6) away from the wrist singularity (|sin q5| > 1e-3 on the pose's own branch).

    Near it, J4/J6 carry the pose's rounding amplified by 1/|sin q5|: at |sin q5| = 2.6e-4 the two solvers differed
    by 1.3e-12 (a hypothesis example), so 1e-12 is asserted where that amplification stays under 1e3."""
    return np.abs(np.sin(q[:, 4])) > 1e-3


def test_fk_kernel_equals_the_numpy_fk_entries() -> None:
    q = np.random.default_rng(0).uniform(-4.0, 4.0, (200, 6))
    T = forward_kinematics_opw(q)
    e = ref._flange_pose_entries(ref._internal_angles([q[:, j].copy() for j in range(6)], RX60_OPW), RX60_OPW)
    for k, (r, c) in enumerate(zip(ref._ENTRY_ROWS, ref._ENTRY_COLS, strict=True)):
        np.testing.assert_allclose(T[:, r, c], e[k], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(T[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (200, 1)))


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.float64, (16, 6), elements=st.floats(-3.3, 3.3)),
    arrays(np.float64, (16, 6), elements=st.floats(-0.05, 0.05)),
    st.booleans(),
)
def test_kernel_branches_equal_the_numpy_solver(q: np.ndarray, noise: np.ndarray, moved: bool) -> None:
    """Reachable poses (FK of any joints) and, moved by up to 5 cm / 0.05 rad, poses off the arm's reach:
    the same valid branches, the same joints to 1e-12 where the wrist is regular."""
    T = _poses(q, noise if moved else 0.0 * noise)
    new = opw_inverse_kinematics(T)
    old = ref.solve(T, RX60_OPW)
    # rows whose every branch has a regular wrist (a moved pose may still be singular: the noise may be 0)
    regular = _regular_wrist(q) | (moved & np.all(~old.valid | (np.abs(np.sin(old.q[:, :, 4])) > 1e-3), axis=1))
    np.testing.assert_array_equal(new.valid[regular], old.valid[regular])
    np.testing.assert_array_equal(np.isnan(new.q), ~new.valid[:, :, None].repeat(6, axis=2))
    gap = _wrapped_gap(new.q[regular], old.q[regular])
    assert np.nanmax(gap, initial=0.0) <= 1e-12


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.float64, (16, 6), elements=st.floats(-3.3, 3.3)),
    arrays(np.float64, (16, 6), elements=st.floats(-0.3, 0.3)),
    st.floats(0.3, 1.0),
    arrays(np.float64, 6, elements=st.floats(-3.0, 3.0)),
)
def test_kernel_limits_and_nearest_branch_equal_the_numpy_solver(
    q: np.ndarray, noise: np.ndarray, shrink: float, q_ref: np.ndarray
) -> None:
    """Limits narrowed so that many branches fall outside, a reference anywhere: the same branches within
    limits, the same ±2π shifts, the same nearest branch."""
    q = q.copy()
    q[:, 4] = np.where(np.abs(np.sin(q[:, 4])) < 1e-3, 0.5, q[:, 4])  # regular wrists: joints defined
    T = _poses(q, noise)
    lower, upper = shrink * Q_LOWER, shrink * Q_UPPER
    new = opw_inverse_kinematics_within_limits(T, RX60_OPW, lower, upper)
    old = ref.within_limits(ref.solve(T, RX60_OPW), lower, upper)
    np.testing.assert_array_equal(new.valid, old.valid)
    np.testing.assert_allclose(new.q, old.q, rtol=1e-12, atol=1e-12)  # NaN where invalid, in both
    plain = solutions_within_limits(opw_inverse_kinematics(T), lower, upper)
    np.testing.assert_array_equal(plain.valid, new.valid)
    np.testing.assert_array_equal(plain.q, new.q)
    w = np.array([1.0, 1.0, 1.0, 0.5, 0.5, 0.2])
    nearest_new = nearest_solution_unchecked(new, q_ref[None], w)
    nearest_old = ref.nearest(old, q_ref[None], w)
    np.testing.assert_array_equal(nearest_new.reachable, nearest_old.reachable)
    # the same weighted distance to q_ref; the same branch unless two branches tie to rounding (then either
    # is "the nearest": hypothesis found a pose whose two wrist branches are 1e-12 apart in cost)
    cost_new = np.sqrt(np.sum(w * (nearest_new.q - q_ref) ** 2, axis=1))
    cost_old = np.sqrt(np.sum(w * (nearest_old.q - q_ref) ** 2, axis=1))
    np.testing.assert_allclose(cost_new, cost_old, rtol=1e-9, atol=1e-9)
    same = nearest_new.branch == nearest_old.branch
    np.testing.assert_allclose(nearest_new.q[same], nearest_old.q[same], rtol=1e-12, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    arrays(np.float64, (8, 6), elements=st.floats(-3.0, 3.0)),
    st.sampled_from([0.0, 1e-13, -1e-13, 1e-9, math.pi]),
)
def test_kernel_at_the_wrist_singularity_reaches_the_pose_on_the_numpy_solvers_branches(
    q: np.ndarray, q5: float
) -> None:
    """q5 ≈ 0 or π: the numpy solver and the kernel may split q4 + q6 differently (both exact); both keep
    the same branches and every kernel branch reaches the pose."""
    q = q.copy()
    q[:, 4] = q5
    T = forward_kinematics_opw(q)
    new = opw_inverse_kinematics(T)
    old = ref.solve(T, RX60_OPW)
    np.testing.assert_array_equal(new.valid, old.valid)
    rows, branches = np.nonzero(new.valid)
    T_fk = forward_kinematics_opw(new.q[rows, branches])
    np.testing.assert_allclose(T_fk, T[rows], atol=1e-9)
    # the combination the pose defines: q4 + q6 at q5 ≈ 0, q4 − q6 at q5 ≈ π
    # (Rz(q4)·Ry(π)·Rz(q6) = Rz(q4 − q6)·Ry(π))
    sign_new = np.sign(np.cos(new.q[rows, branches, 4]))
    sign_old = np.sign(np.cos(old.q[rows, branches, 4]))
    np.testing.assert_array_equal(sign_new, sign_old)
    combo_new = new.q[rows, branches, 3] + sign_new * new.q[rows, branches, 5]
    combo_old = old.q[rows, branches, 3] + sign_old * old.q[rows, branches, 5]
    assert np.max(_wrapped_gap(combo_new, combo_old), initial=0.0) <= 1e-9


@settings(max_examples=30, deadline=None)
@given(
    arrays(np.float64, (8, 6), elements=st.floats(-3.0, 3.0)),
    st.tuples(*[st.sampled_from([1, -1])] * 6),
    st.tuples(*[st.floats(-1.0, 1.0)] * 6),
)
def test_kernel_offsets_and_signs_equal_the_numpy_solver(q: np.ndarray, signs, offsets) -> None:
    params = OpwParameters(
        a1=0.05, a2=-0.03, b=0.049, c1=0.341, c2=0.29, c3=0.31, c4=0.065, offsets=offsets, sign_corrections=signs
    )
    T = forward_kinematics_opw(q, params)
    new = opw_inverse_kinematics(T, params)
    old = ref.solve(T, params)
    theta5 = q[:, 4] * np.array(signs)[4] - offsets[4]
    regular = np.abs(np.sin(theta5)) > 1e-4
    np.testing.assert_array_equal(new.valid[regular], old.valid[regular])
    assert np.nanmax(_wrapped_gap(new.q[regular], old.q[regular]), initial=0.0) <= 1e-12


def test_a_non_finite_pose_without_validation_has_no_branch() -> None:
    T = forward_kinematics_opw(np.array([0.3, -0.4, 1.0, 0.5, 0.8, -0.2]))
    T[0, 1, 3] = math.nan
    sol = opw_inverse_kinematics(T, validate=False)
    assert not sol.valid.any()
    assert np.isnan(sol.q).all()
