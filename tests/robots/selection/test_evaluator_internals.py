"""The evaluator's hot-path shortcuts compute what the checked public functions compute."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from config.loader import load_cell
from robots.collision.errors import InvalidPoseError
from robots.collision.line_of_sight import line_of_sight_segment, line_of_sight_segments
from robots.collision.obstacle import validated_poses
from robots.geometry.se3 import pose_inverse, pose_matrix, quat_exp
from robots.indices.collision_risk import transfer_time, transfer_times
from robots.indices.manipulability import directional_manipulability_svd
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps
from robots.selection.evaluator import _scaled_svd

L = 0.3


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), log_cond=st.floats(0.0, 12.0), tr=st.booleans())
def test_eigen_route_gives_the_svd_factors_psi_and_sigma_min(seed: int, log_cond: float, tr: bool) -> None:
    """σ and ψ(u) from _scaled_svd match numpy's SVD, also for ill-conditioned (even singular) Jacobians."""
    rng = np.random.default_rng(seed)
    m = 3 if tr else 6
    U0, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    V0, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    sigma0 = np.geomspace(1.0, 10.0**-log_cond, 6)
    J = U0 @ np.diag(sigma0) @ V0.T
    J = np.stack([J, rng.normal(size=(6, 6)), np.zeros((6, 6))])
    valid = np.array([True, True, False])
    U, s = _scaled_svd(J, valid, L, tr)
    Js = J[:, :m].copy()
    if not tr:
        Js[:, 3:] *= L
    U_ref, s_ref, _ = np.linalg.svd(Js[:2], full_matrices=False)
    np.testing.assert_allclose(s[:2], s_ref, rtol=1e-9, atol=1e-15)
    u = rng.normal(size=(2, m))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    psi = directional_manipulability_svd(U[:2], s[:2], u)
    psi_ref = directional_manipulability_svd(U_ref, s_ref, u)
    np.testing.assert_allclose(psi, psi_ref, rtol=1e-9, atol=1e-15)
    np.testing.assert_array_equal(s[2], 0.0)  # invalid samples are not decomposed


def test_batched_transfer_times_equal_the_checked_scalar() -> None:
    cell = load_cell("inspection")
    rng = np.random.default_rng(3)
    v = np.full(6, 2.0)
    q_from, q_pre, q_grasp = rng.normal(size=6), rng.normal(size=(5, 6)), rng.normal(size=(5, 6))
    batch = transfer_times(q_from, q_pre, q_grasp, v, collision=cell.method.collision, gripper=cell.gripper)
    loop = [
        transfer_time(q_from, q_pre[j], q_grasp[j], v, collision=cell.method.collision, gripper=cell.gripper)
        for j in range(5)
    ]
    np.testing.assert_allclose(batch, loop, rtol=0.0, atol=1e-15)
    cell.method.collision.t_transf_s = 2.5
    np.testing.assert_array_equal(
        transfer_times(q_from, q_pre, q_grasp, v, collision=cell.method.collision, gripper=cell.gripper), 2.5
    )


def test_unvalidated_ik_equals_validated_ik() -> None:
    cell = load_cell("inspection")
    arm = ArmModel(cell.robots[0], cell.gripper)
    rng = np.random.default_rng(4)
    T = pose_matrix(
        np.array([0.0, 0.0, 0.45]) + rng.normal(scale=0.03, size=(40, 3)),
        quat_exp(rng.normal(scale=0.2, size=(40, 3))),
    )
    T_to = pose_inverse(object_grasps(cell.object))[np.arange(40) % 6]  # every grasp
    q_ref = np.array(cell.robots[0].home_q)
    a = arm.ik(T, T_to, q_ref)
    b = arm.ik(T, T_to, q_ref, validate=False)
    np.testing.assert_array_equal(a.reachable, b.reachable)
    assert a.reachable.any()
    np.testing.assert_array_equal(a.q[a.reachable], b.q[b.reachable])


def test_batched_line_of_sight_and_pose_checks() -> None:
    rng = np.random.default_rng(5)
    cam = np.array([0.82, 0.0, 0.45])
    objs = rng.normal(scale=0.3, size=(6, 3))
    objs[0] = cam  # at the camera: a zero-length axis
    batch = line_of_sight_segments(cam, objs, clearance=0.07)
    for i in range(6):
        np.testing.assert_allclose(batch[i], line_of_sight_segment(cam, objs[i], clearance=0.07), atol=1e-15)
    T = pose_matrix(objs, quat_exp(rng.normal(size=(6, 3))))
    np.testing.assert_array_equal(validated_poses(T, what="T"), T)
    bad = T.copy()
    bad[3, :3, :3] *= 1.01  # not orthonormal
    with pytest.raises(InvalidPoseError):
        validated_poses(bad, what="T")
    bad = T.copy()
    bad[2, 3, 0] = 0.5  # last row
    with pytest.raises(InvalidPoseError):
        validated_poses(bad, what="T")
    bad = T.copy()
    bad[1, 0, 3] = np.nan
    with pytest.raises(InvalidPoseError):
        validated_poses(bad, what="T")
