"""What a cell can do, computed from the core alone: reach per arm and grasp, and the indices of §III.

- :func:`reach_table`: for every arm and grasp, whether the closed-form IK (within the joint limits) reaches
  the object's initial pose, and over how much of a full turn of the object about the world's vertical
  through its centre it does (the inspection task turns the cube so);
- :func:`grasp_indices`: RJ (Eq. 2), Φ (Eq. 8), CR (Eq. 10), Reval (Eq. 11) and Q (Eq. 12) of every arm on
  every grasp for one object pose held still, each (arm, grasp) evaluated by a fresh
  :class:`~robots.selection.evaluator.Evaluator` as if that arm held the object with that grasp (the others
  at ``home_q``), so no history of one enters another.

Used by ``vrobot check-cell`` (:mod:`server.check_cell_command`) and ``vrobot indices``
(:mod:`server.indices_command`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig

Array = npt.NDArray[np.float64]

YAW_STEPS = 72
"""Orientations of the object's turn about the vertical in :func:`reach_table` (5° apart)."""
FACES = ("+x", "-x", "+y", "-y", "+z", "-z")
"""Grasp index → cube face (robots.kinematics.cube_grasps)."""


@dataclass(frozen=True)
class GraspReach:
    robot_id: str
    grasp: int
    at_initial_pose: bool
    """The IK within limits reaches the object's initial pose with this grasp."""
    turn_fraction: float
    """Share of the object's orientations about the vertical (through its initial pose) reached [0, 1]."""


@dataclass(frozen=True)
class GraspIndices:
    robot_id: str
    grasp: int
    reachable: bool
    RJ: float
    Phi: float
    CR: float
    Reval: float
    Q: float
    reason: str | None
    """Why the arm is not a candidate on this grasp (the evaluator's words), or None."""


def _T_tool_object(cell: CellConfig) -> Array:
    from robots.geometry.se3 import pose_inverse
    from robots.kinematics.cube_grasps import object_grasps

    return pose_inverse(np.asarray(object_grasps(cell.object), dtype=np.float64))


def _yaw_turn(T_world_object: Array, steps: int) -> Array:
    """(steps, 4, 4): ``T_world_object`` turned about the world's z axis through its origin."""
    out = np.repeat(T_world_object[None], steps, axis=0)
    for i, a in enumerate(np.linspace(0.0, 2.0 * np.pi, steps, endpoint=False)):
        c, s = np.cos(a), np.sin(a)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        out[i, :3, :3] = Rz @ T_world_object[:3, :3]
    return out


def reach_table(cell: CellConfig) -> list[GraspReach]:
    """Reach of every arm on every grasp (see the module docstring)."""
    from robots.geometry.se3 import pose_matrix
    from robots.kinematics.arm_model import ArmModel

    o = cell.object.initial_pose
    T0 = pose_matrix(o.position, o.orientation)
    T_turn = _yaw_turn(T0, YAW_STEPS)
    T_tool_object = _T_tool_object(cell)
    rows = []
    for robot in cell.robots:
        arm = ArmModel(robot, cell.gripper)
        q_ref = np.asarray(robot.home_q, dtype=np.float64)
        for g in range(6):
            at = bool(arm.ik(T0[None], T_tool_object[g], q_ref).reachable[0])
            turn = arm.ik(T_turn, T_tool_object[g], q_ref).reachable
            rows.append(GraspReach(robot.id, g, at, float(np.mean(turn))))
    return rows


def grasp_indices(cell: CellConfig, T_world_object: Array) -> list[GraspIndices]:
    """The indices of every arm on every grasp for the object held still at ``T_world_object`` (4, 4)."""
    from robots.collision.collision_scene import CollisionScene
    from robots.kinematics.arm_model import ArmModel
    from robots.selection.evaluator import Evaluator
    from robots.selection.selection_result import EvaluationInput, OperatorTrajectory, RobotInput

    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    scene = CollisionScene(cell)
    T_tool_object = _T_tool_object(cell)
    T_s = cell.method.timing.selection_period_s
    n = cell.method.prediction.window_max
    times = np.arange(n, dtype=np.float64) * T_s
    p, q_wxyz = _position_quat(T_world_object)
    still = OperatorTrajectory(  # held still: the same pose at every sample of the predictor's window
        times_s=times, positions=np.repeat(p[None], n, axis=0), orientations_wxyz=np.repeat(q_wxyz[None], n, 0)
    )
    rows = []
    for robot in cell.robots:
        arm = arms[robot.id]
        for g in range(6):
            home = np.asarray(robot.home_q, dtype=np.float64)
            sol = arm.ik(T_world_object[None], T_tool_object[g], home)
            if not bool(sol.reachable[0]):
                nan = float("nan")
                rows.append(GraspIndices(robot.id, g, False, nan, nan, nan, nan, nan, "unreachable"))
                continue
            inputs = tuple(
                RobotInput(
                    robot_id=r.id,
                    q=sol.q[0] if r.id == robot.id else np.asarray(r.home_q, dtype=np.float64),
                    holding=r.id == robot.id,
                    grasp=g if r.id == robot.id else None,
                )
                for r in cell.robots
            )
            ev = Evaluator(cell, arms, scene)
            result = ev.evaluate(
                EvaluationInput(
                    time_s=float(times[-1]),
                    robots=inputs,
                    trajectory=still,
                    active_id=robot.id,
                    T_world_object=T_world_object,
                    busy_grasps=frozenset({g}),
                    object_held=True,
                )
            )
            e = result.robots[robot.id]
            rows.append(GraspIndices(robot.id, g, True, e.RJ, e.Phi, e.CR, e.Reval, e.Q, e.reason))
    return rows


def _position_quat(T: Array) -> tuple[Array, Array]:
    from robots.geometry.se3 import pose_to_position_quat

    p, q = pose_to_position_quat(T)
    return np.asarray(p, dtype=np.float64), np.asarray(q, dtype=np.float64)


__all__ = ["FACES", "GraspIndices", "GraspReach", "grasp_indices", "reach_table"]
