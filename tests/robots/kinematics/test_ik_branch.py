"""robots.kinematics.ik_branch: the branch an arm is on, and poses solved on it (never on a flipped twin)."""

from __future__ import annotations

import numpy as np
import pytest

from config.loader import load_cell
from robots.geometry.se3 import pose_inverse, translation
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps
from robots.kinematics.ik_branch import approach_branches, follow_branch, measured_branches, on_branch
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
    G = T_TOOL_OBJECT.shape[0]  # the cell's grasps (every face, at each of its jaw angles)
    compared = differ_from_nearest = 0
    for _ in range(40):
        T = np.eye(4)
        T[:3, 3] = np.array([0.0, 0.0, 0.45]) + rng.uniform(-0.05, 0.05, 3)
        yaw = rng.uniform(-0.8, 0.8)
        T[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
        now = arm.ik_all(np.broadcast_to(T, (G, 4, 4)), T_TOOL_OBJECT)
        T_pre = np.stack(
            [T @ T_OBJECT_TOOL[g] @ translation(0.0, 0.0, -standoff) @ T_TOOL_OBJECT[g] for g in range(G)]
        )
        pre = arm.ik_all(T_pre, T_TOOL_OBJECT)
        b = approach_branches(pre, now, q_arm)
        nearest = arm.ik(np.broadcast_to(T, (G, 4, 4)), T_TOOL_OBJECT, q_arm)
        for g in range(G):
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


def test_a_joint_wrapped_by_a_full_turn_on_its_branch_is_not_reached_continuously() -> None:
    """J6 at −3.05 turned 0.3 rad further needs −3.35: on its branch that pose shows up wrapped at
    −3.35 + 2π = 2.93, inside the ±3.1 limits but a full turn away. Only the continuity check refuses it."""
    q_m = np.array([0.0, 0.3, 1.2, 1.0, 1.0, -3.05])
    q_past = q_m + np.array([0.0, 0.0, 0.0, 0.0, 0.0, -0.3])
    T_to = T_TOOL_OBJECT[0]
    b = measured_branches(ARM.ik_all(ARM.object_pose(q_m, T_to), T_to), q_m)
    past = ARM.ik_all(ARM.object_pose(q_past, T_to), T_to)
    label_only = on_branch(past, b)
    assert label_only.reachable[0]
    assert label_only.q[0, 5] == pytest.approx(q_past[5] + 2.0 * np.pi, abs=1e-9)
    assert not on_branch(past, b, q_m).reachable[0]
    near = ARM.ik_all(ARM.object_pose(q_m + np.array([0, 0, 0, 0, 0, 0.3]), T_to), T_to)  # back from the limit
    assert on_branch(near, b, q_m).reachable[0]


def test_following_a_branch_stops_where_it_is_lost_for_good() -> None:
    """J6 swept from −2.9 to −3.4 and back to −2.9 on one branch: the arm's branch is lost at the limit
    (−3.1) and the path stops there, even where the wrapped twin (−3.4 + 2π) is back within limits."""
    q6 = np.r_[np.linspace(-2.9, -3.4, 11), np.linspace(-3.4, -2.9, 11)[1:]]
    Q = np.tile([0.0, 0.3, 1.2, 1.0, 1.0, 0.0], (q6.size, 1))
    Q[:, 5] = q6
    T_to = T_TOOL_OBJECT[0]
    sol = ARM.ik_all(np.stack([ARM.object_pose(q, T_to) for q in Q]), np.broadcast_to(T_to, (q6.size, 4, 4)))
    b = int(measured_branches(OpwSolutions(sol.q[:1], sol.valid[:1]), Q[0])[0])
    path = follow_branch(sol, b, Q[0])
    inside = q6 >= ARM.q_lower[5]
    first_out = int(np.argmin(inside))
    assert path.reachable[:first_out].all()
    np.testing.assert_allclose(path.q[:first_out], Q[:first_out], atol=1e-9)
    assert not path.reachable[first_out:].any()
    assert inside[-1]  # the path comes back within limits: the arm on its branch does not get there
