"""robots.kinematics.ik_branch: the branch an arm is on, and poses solved on it (never on a flipped twin)."""

from __future__ import annotations

import numpy as np
import pytest

from config.loader import load_cell
from robots.geometry.se3 import pose_inverse, translation
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps
from robots.kinematics.ik_branch import approach_branches, measured_branches, on_branch
from robots.kinematics.ik_solution import OpwSolutions
from robots.planning.arm_ik import approach_branch

CELL = load_cell("inspection")
ARM = ArmModel(CELL.robots[0], CELL.gripper)
T_OBJECT_TOOL = np.asarray(object_grasps(CELL.object))
T_TOOL_OBJECT = pose_inverse(T_OBJECT_TOOL)


@pytest.mark.parametrize(
    ("q", "branch"),
    [
        ([0.3, 0.4, 1.0, 0.5, 0.8, -0.2], 0),
        ([0.3, 0.4, 1.0, 0.5, -0.8, -0.2], 4),
        ([0.3, 1.2, -0.5, 0.5, 0.8, -0.2], 1),
    ],
)
def test_the_measured_branch_is_the_one_the_measured_joints_lie_on(q: list[float], branch: int) -> None:
    q_m = np.array(q)
    now = ARM.ik_all(ARM.object_pose(q_m, T_TOOL_OBJECT[0]), T_TOOL_OBJECT[0])
    b = measured_branches(now, q_m)
    assert b.tolist() == [branch]
    np.testing.assert_allclose(now.q[0, branch], q_m, atol=1e-9)


def test_a_pose_past_the_limit_on_its_branch_is_unreachable_though_its_flipped_twin_is_not() -> None:
    """J6 at −3.05, turned 0.1 rad further: the arm's branch needs −3.15 (limit −3.1); another branch reaches
    the pose within limits, and the nearest-branch IK takes it."""
    q_m = np.array([0.0, 0.3, 1.2, 1.0, 1.0, -3.05])
    q_past = q_m + np.array([0.0, 0.0, 0.0, 0.0, 0.0, -0.1])
    T_to = T_TOOL_OBJECT[0]
    b = measured_branches(ARM.ik_all(ARM.object_pose(q_m, T_to), T_to), q_m)
    past = ARM.ik_all(ARM.object_pose(q_past, T_to), T_to)
    nearest = ARM.ik(ARM.object_pose(q_past, T_to), T_to, q_m)
    assert nearest.reachable[0]
    assert nearest.branch[0] != b[0]  # another branch: only a flip gets there
    followed = on_branch(past, b)
    assert not followed.reachable[0]
    assert followed.branch[0] == -1
    assert np.isnan(followed.q[0]).all()
    back = on_branch(ARM.ik_all(ARM.object_pose(q_m, T_to), T_to), b)  # and the pose it is at is on it
    np.testing.assert_allclose(back.q[0], q_m, atol=1e-9)


def test_approach_branches_are_those_the_handover_approaches_on() -> None:
    """Over poses of the cube and every grasp: the branch valid at both ends of the approach whose pre-grasp is
    nearest the arm is the one :func:`approach_branch` follows along the whole leg (its grasp end)."""
    rng = np.random.default_rng(7)
    q_arm = np.array(CELL.robots[1].home_q)
    arm = ArmModel(CELL.robots[1], CELL.gripper)
    standoff = CELL.object.pregrasp_standoff
    legs = np.linspace(standoff, 0.0, 9)
    compared = differ_from_nearest = 0
    for _ in range(40):
        T = np.eye(4)
        T[:3, 3] = np.array([0.0, 0.0, 0.45]) + rng.uniform(-0.05, 0.05, 3)
        yaw = rng.uniform(-0.8, 0.8)
        T[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
        now = arm.ik_all(np.broadcast_to(T, (6, 4, 4)), T_TOOL_OBJECT)
        T_pre = np.stack(
            [T @ T_OBJECT_TOOL[g] @ translation(0.0, 0.0, -standoff) @ T_TOOL_OBJECT[g] for g in range(6)]
        )
        pre = arm.ik_all(T_pre, T_TOOL_OBJECT)
        b = approach_branches(pre, now, q_arm)
        nearest = arm.ik(np.broadcast_to(T, (6, 4, 4)), T_TOOL_OBJECT, q_arm)
        for g in range(6):
            T_tos = np.stack([pose_inverse(T_OBJECT_TOOL[g] @ translation(0.0, 0.0, -d)) for d in legs])
            path = approach_branch(arm, T, T_tos, q_arm)
            if path is None:
                continue
            assert b[g] >= 0
            np.testing.assert_allclose(now.q[g, b[g]], path[-1], atol=1e-9)
            compared += 1
            differ_from_nearest += int(not np.allclose(nearest.q[g], path[-1]))
    assert compared >= 40
    assert differ_from_nearest >= 1  # the nearest branch at the grasp is not always the approach's


def test_without_a_branch_valid_at_both_ends_the_nearest_at_the_grasp_is_kept() -> None:
    q = np.full((2, 8, 6), np.nan)
    q[:, 2] = 0.1
    q[:, 5] = 0.4
    valid_grasp = np.zeros((2, 8), dtype=bool)
    valid_grasp[:, [2, 5]] = True
    valid_pre = np.zeros((2, 8), dtype=bool)
    valid_pre[0, 5] = True  # row 0: only branch 5 reaches both; row 1: no branch reaches the pre-grasp
    b = approach_branches(OpwSolutions(q, valid_pre), OpwSolutions(q, valid_grasp), np.zeros(6))
    assert b.tolist() == [5, 2]
