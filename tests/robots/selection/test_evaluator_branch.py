"""The evaluator follows the IK branch each arm is on (issue 11, item 2): RJ and Φ see the limits of the
branch the arm can actually move on, never those of a flipped twin it could only reach by a flip."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import numpy.typing as npt

from robots.geometry.se3 import matrix_to_quat, pose_inverse, translation
from robots.planning.arm_ik import approach_branch
from robots.selection.evaluator import Evaluator
from robots.selection.selection_result import EvaluationInput, OperatorTrajectory, RobotInput

sys.path.insert(0, str(Path(__file__).parent))
from evaluator_helpers import holder_input, line_trajectory, make_evaluator

Array = npt.NDArray[np.float64]
T_S = 0.144
HOME = np.array([0.0, 0.3, 1.2, 0.0, 1.2, 0.0])


def _wrist_turn_input(ev: Evaluator, cycle: int, *, grasp: int = 0) -> EvaluationInput:
    """R1 holds the cube and turns its wrist (J6) toward −3.1 at 0.35 rad/s; the operator's object
    trajectory is the FK of that motion. On the arm's branch the predicted poses run into J6's limit; on the
    flipped branch (q4 − π, −q5, q6 + π) they are mid-range."""
    arm = ev.arms["R1"]
    T_to = ev.T_tool_object[grasp]

    def q_at(t: float) -> Array:
        return np.array([0.0, 0.3, 1.2, 1.0, 1.0, -2.6 - 0.35 * t])

    t_now = 1.0 + cycle * T_S
    ts = t_now - (11 - np.arange(12)) * T_S
    Ts = np.stack([arm.object_pose(q_at(t - 1.0), T_to) for t in ts])
    traj = OperatorTrajectory(ts, Ts[:, :3, 3].copy(), np.stack([matrix_to_quat(T[:3, :3]) for T in Ts]))
    return EvaluationInput(
        time_s=float(t_now),
        robots=(RobotInput("R1", q_at(t_now - 1.0), True, grasp), RobotInput("R2", HOME.copy(), False, None)),
        trajectory=traj,
        active_id="R1",
        T_world_object=Ts[-1],
        busy_grasps=frozenset({grasp}),
    )


def test_an_active_wrist_nearing_its_j6_limit_sees_rj_fall_not_rise() -> None:
    ev = make_evaluator("inspection")
    rj, j6, q6 = [], [], []
    for cycle in range(10):  # J6 from −2.60 to −3.05 (limit −3.1); the horizon (0.72 s) crosses it from cycle 5
        inp = _wrist_turn_input(ev, cycle)
        e = ev.evaluate(inp).robots["R1"]
        rj.append(e.RJ)
        j6.append(float(e.J_bar[5]))
        q6.append(float(inp.robots[0].q[5]))
    assert q6[-1] > ev.arms["R1"].q_lower[5]  # the arm itself stays within its limits
    # the nearest-branch IK scored the predicted poses past the limit on the flipped wrist: J6's J̄ rose
    # 0.32 → 0.44 and RJ stayed ≈ 0.18 while J6 went to −3.05
    assert np.all(np.diff(j6) < 0.0), j6
    assert np.all(np.diff(rj) < 0.0), rj
    assert rj[-1] < 0.1 * rj[0]


def test_a_free_candidate_is_scored_on_the_branch_its_approach_ends_on() -> None:
    """The handover approaches on :func:`approach_branch` (one branch along pre-grasp → grasp, the pre-grasp
    nearest the arm's joints). Its q_grasp is where the evaluator scores it: it must be that configuration,
    not the branch nearest the arm's joints at the grasp (which can be the flipped wrist of the approach)."""
    ev0 = make_evaluator("inspection")
    p0 = np.array(ev0.cell.object.initial_pose.position)
    arm = ev0.arms["R2"]
    standoff = ev0.cell.object.pregrasp_standoff
    legs = np.linspace(standoff, 0.0, 9)
    compared = 0
    # the cube 15 mm toward R2, turned about z (the inspection task): about 0.1 rad, R2's nearest branch at
    # its best grasp (+y face) is the wrist-flipped twin of the branch its approach takes
    for yaw in np.linspace(0.0, 0.2, 9):
        q = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
        ev = make_evaluator("inspection")
        inp = holder_input(ev, line_trajectory(p0 + np.array([0.0, 0.015, 0.0]), [0.0, 0.0, 0.0], q_wxyz=q))
        e = ev.evaluate(inp).robots["R2"]
        if e.grasp is None or e.q_grasp is None or not np.isfinite(e.t_transf_s):
            continue
        T_ot = ev.T_object_tool[e.grasp]
        T_tos = np.stack([pose_inverse(T_ot @ translation(0.0, 0.0, -d)) for d in legs])
        r2 = next(r for r in inp.robots if r.robot_id == "R2")
        path = approach_branch(arm, inp.T_world_object, T_tos, r2.q)
        assert path is not None
        np.testing.assert_allclose(e.q_grasp, path[-1], atol=1e-9)
        compared += 1
    assert compared >= 5
