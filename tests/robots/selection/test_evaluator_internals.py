"""The evaluator's hot-path shortcuts compute what the checked public functions compute."""

from __future__ import annotations

import numpy as np
import pytest

from config.loader import load_cell
from robots.collision.errors import InvalidPoseError
from robots.collision.line_of_sight import line_of_sight_segment, line_of_sight_segments
from robots.collision.obstacle import validated_poses
from robots.geometry.se3 import pose_inverse, pose_matrix, quat_exp
from robots.indices.collision_risk import transfer_times
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps
from tests.reference.collision_risk_reference import transfer_time

L = 0.3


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
