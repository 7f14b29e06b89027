"""Look-ahead: the active arm's time to trouble and a candidate's grasp window, against the arm's own IK."""

from __future__ import annotations

import math

import numpy as np
import pytest

from config.loader import load_cell
from robots.geometry.se3 import pose_inverse, pose_matrix, quat_exp
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps
from robots.planning.arm_ik import arm_ik
from robots.selection.time_to_trouble import time_to_trouble


@pytest.fixture(scope="module")
def inspection():
    cell = load_cell("inspection")
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    return cell, arms


def _turn(T0: np.ndarray, rate: float, times: np.ndarray) -> np.ndarray:
    """The object turned about world z through its own centre at ``rate`` [rad/s]."""
    out = np.empty((times.size, 4, 4))
    for i, t in enumerate(times):
        R = pose_matrix(np.zeros(3), quat_exp(np.array([0.0, 0.0, rate * t])))
        out[i] = T0
        out[i, :3, :3] = R[:3, :3] @ T0[:3, :3]
    return out


def _forecast(cell, arm, grasp, q0, poses, times):
    T_to = pose_inverse(object_grasps(cell.object)[grasp])
    return time_to_trouble(
        arm,
        T_to[None],
        q0[None],
        poses,
        times,
        sigma_threshold=cell.method.dexterity.sigma_threshold,
        characteristic_length_m=cell.method.dexterity.characteristic_length,
    )[0]


def test_a_turning_cube_meets_the_arms_limit_where_following_it_tick_by_tick_does(inspection) -> None:
    """The forecast's trouble time is where an arm that follows the turn on its branch really gets stuck."""
    cell, arms = inspection
    arm = arms["R1"]
    T0 = pose_matrix(cell.object.initial_pose.position, cell.object.initial_pose.orientation)
    grasp = 3  # −y face: R1 stands on −y
    T_to = pose_inverse(object_grasps(cell.object)[grasp])
    q0 = arm_ik(arm, T0[None], T_to, np.asarray(cell.robot("R1").home_q)).q[0]
    assert np.all(np.isfinite(q0))
    times = np.arange(1, 81) * 0.1
    poses = _turn(T0, 0.25, times)
    f = _forecast(cell, arm, grasp, q0, poses, times)
    assert math.isfinite(f.time_s), "a 2 rad turn at one grasp must end somewhere for an RX60"
    # follow the same turn finely (18 ms), nearest IK within limits and speed: it must fail near f.time_s
    q, dt = q0.copy(), 0.018
    t_stuck = math.inf
    for k in range(1, int(8.0 / dt)):
        T = _turn(T0, 0.25, np.array([k * dt]))[0]
        sol = arm_ik(arm, T[None], T_to, q)
        if not bool(sol.reachable[0]) or np.any(np.abs(sol.q[0] - q) > arm.v_max * dt * 1.05):
            t_stuck = k * dt
            break
        q = sol.q[0]
    if f.reason == "singularity":
        assert f.time_s <= t_stuck + 0.1  # the dexterity guard's threshold comes before the singularity itself
    else:
        assert abs(t_stuck - f.time_s) <= 0.15, (f, t_stuck)


def test_a_still_object_has_no_trouble(inspection) -> None:
    cell, arms = inspection
    arm = arms["R1"]
    T0 = pose_matrix(cell.object.initial_pose.position, cell.object.initial_pose.orientation)
    q0 = arm_ik(arm, T0[None], pose_inverse(object_grasps(cell.object)[3]), np.asarray(cell.robot("R1").home_q)).q[
        0
    ]
    times = np.arange(1, 41) * 0.1
    f = _forecast(cell, arm, 3, q0, np.repeat(T0[None], times.size, axis=0), times)
    assert f.clear
    assert f.reason is None


def test_a_pose_out_of_reach_is_unreachable_at_its_time(inspection) -> None:
    cell, arms = inspection
    arm = arms["R1"]
    T0 = pose_matrix(cell.object.initial_pose.position, cell.object.initial_pose.orientation)
    q0 = arm_ik(arm, T0[None], pose_inverse(object_grasps(cell.object)[3]), np.asarray(cell.robot("R1").home_q)).q[
        0
    ]
    times = np.arange(1, 11) * 0.1
    poses = np.repeat(T0[None], times.size, axis=0)
    poses[6:, 2, 3] = 3.0  # 3 m up from 0.7 s on
    f = _forecast(cell, arm, 3, q0, poses, times)
    assert f.reason == "unreachable"
    assert f.time_s == pytest.approx(0.7)
