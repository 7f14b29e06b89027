"""Real evaluator inputs on the shipped cells, shared by the evaluator tests."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from config.loader import load_cell
from config.schema import CellConfig
from robots.collision.collision_scene import CollisionScene
from robots.geometry.se3 import pose_matrix
from robots.kinematics.arm_model import ArmModel
from robots.selection.evaluator import Evaluator
from robots.selection.selection_result import EvaluationInput, OperatorTrajectory, RobotInput

Array = npt.NDArray[np.float64]


def make_evaluator(cell: CellConfig | str) -> Evaluator:
    c = load_cell(cell) if isinstance(cell, str) else cell
    arms = {r.id: ArmModel(r, c.gripper) for r in c.robots}
    return Evaluator(c, arms, CollisionScene(c))


def holding_grasp(ev: Evaluator, robot_id: str, T_world_object: Array, q_ref: Array) -> tuple[int, Array]:
    """The first grasp with which ``robot_id`` reaches the object (IK from ``q_ref``), and its joints."""
    arm = ev.arms[robot_id]
    for g in range(6):
        s = arm.ik(T_world_object, ev.T_tool_object[g], q_ref)
        if s.reachable[0]:
            return g, s.q[0]
    raise AssertionError(f"{robot_id} reaches the object with no grasp")


def line_trajectory(
    p_end: npt.ArrayLike,
    velocity: npt.ArrayLike,
    *,
    n: int = 12,
    T_s: float = 0.144,
    t_end: float | None = None,
    q_wxyz: npt.ArrayLike | None = None,
) -> OperatorTrajectory:
    """n samples at T_s ending at ``p_end`` [m], moving at constant ``velocity`` (3,) [m/s]."""
    t_last = (n - 1) * T_s if t_end is None else t_end
    t = t_last - (n - 1 - np.arange(n, dtype=np.float64)) * T_s
    p = np.asarray(p_end, dtype=np.float64) + np.outer(t - t_last, np.asarray(velocity, dtype=np.float64))
    q = np.tile([1.0, 0.0, 0.0, 0.0] if q_wxyz is None else q_wxyz, (n, 1))
    return OperatorTrajectory(t, p, q)


def holder_input(
    ev: Evaluator,
    traj: OperatorTrajectory,
    *,
    holder: str | None = None,
    grasp: int | None = None,
    q_others: dict[str, Array] | None = None,
    faults: dict[str, str] | None = None,
    q_ref: Array | None = None,
) -> EvaluationInput:
    """The cell's initial holder (or ``holder``) holds the object at the trajectory's last pose (IK);
    every other robot stands at its home (or ``q_others``)."""
    cell = ev.cell
    holder = holder or cell.object.initial_holder or cell.robots[0].id
    T = pose_matrix(traj.positions[-1], traj.orientations_wxyz[-1])
    q_home = {r.id: np.asarray(r.home_q, dtype=np.float64) for r in cell.robots}
    ref = q_home[holder] if q_ref is None else q_ref
    if grasp is None:
        grasp, q_hold = holding_grasp(ev, holder, T, ref)
    else:
        s = ev.arms[holder].ik(T, ev.T_tool_object[grasp], ref)
        assert s.reachable[0], "the holder cannot reach the object with that grasp"
        q_hold = s.q[0]
    faults = faults or {}
    robots = []
    for r in cell.robots:
        f = faults.get(r.id)
        if r.id == holder:
            robots.append(RobotInput(r.id, q_hold, True, grasp, faulted=f is not None, fault_reason=f))
        else:
            q = (q_others or {}).get(r.id, q_home[r.id])
            robots.append(RobotInput(r.id, q, False, None, faulted=f is not None, fault_reason=f))
    return EvaluationInput(
        time_s=float(traj.times_s[-1]),
        robots=tuple(robots),
        trajectory=traj,
        active_id=holder,
        T_world_object=T,
        busy_grasps=frozenset({grasp}),
    )
