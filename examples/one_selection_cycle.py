"""The algorithm core as a library: load a cell, evaluate one selection cycle (§III–IV), print the indices.

    python examples/one_selection_cycle.py [inspection|pipe]

No service, no sockets, no viewer: the arm models, the IK, the evaluator (Eqs. 1–13 and the look-ahead) and
the cell's own cube grasps. The operator has been turning the cube about z at 0.25 rad/s for a second.
"""

from __future__ import annotations

import sys

import numpy as np

from config.loader import load_cell
from robots.collision.collision_scene import CollisionScene
from robots.geometry.se3 import pose_inverse, pose_matrix, quat_exp, quat_multiply
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps
from robots.planning.arm_ik import arm_ik
from robots.selection.evaluator import Evaluator
from robots.selection.selection_result import EvaluationInput, OperatorTrajectory, RobotInput

cell = load_cell(sys.argv[1] if len(sys.argv) > 1 else "inspection")
arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
evaluator = Evaluator(cell, arms, CollisionScene(cell))

# one second of the operator's trajectory, sampled every T_s: the cube turning about world z in place
T_s = cell.method.timing.selection_period_s
times = np.arange(8, dtype=np.float64) * T_s
p0, q0 = np.asarray(cell.object.initial_pose.position), np.asarray(cell.object.initial_pose.orientation)
quats = np.stack([quat_multiply(quat_exp(np.array([0.0, 0.0, 0.25 * t])), q0) for t in times])
T_now = pose_matrix(p0, quats[-1])

# the initial holder on its first reachable grasp, every other arm at home
holder = cell.object.initial_holder or cell.robots[0].id
robots = []
for r in cell.robots:
    q = np.asarray(r.home_q, dtype=np.float64)
    grasp = None
    if r.id == holder:
        for g, T_object_tool in enumerate(object_grasps(cell.object)):
            sol = arm_ik(arms[r.id], T_now[None], pose_inverse(T_object_tool), q)
            if bool(sol.reachable[0]):
                q, grasp = sol.q[0], g
                break
    robots.append(RobotInput(r.id, q, holding=r.id == holder, grasp=grasp))

result = evaluator.evaluate(
    EvaluationInput(
        time_s=float(times[-1]),
        robots=tuple(robots),
        trajectory=OperatorTrajectory(times, np.repeat(p0[None], times.size, axis=0), quats),
        active_id=holder,
        T_world_object=T_now,
        busy_grasps=frozenset(r.grasp for r in robots if r.grasp is not None),
    )
)
print(f"selected: {result.selected}  (hold: {result.hold_reason}; speed scale {result.operator_speed_scale:.2f})")
print(f"{'robot':6s} {'grasp':>5s} {'RJ':>6s} {'Phi':>6s} {'CR':>6s} {'Reval':>6s} {'Q':>7s}  trouble in")
for rid, ev in result.robots.items():
    print(
        f"{rid:6s} {ev.grasp!s:>5s} {ev.RJ:6.3f} {ev.Phi:6.3f} {ev.CR:6.3f} {ev.Reval:6.3f} {ev.Q:7.4f}  "
        f"{ev.time_to_trouble_s:.1f} s ({ev.trouble or 'none'}){'  out: ' + ev.reason if ev.reason else ''}"
    )
