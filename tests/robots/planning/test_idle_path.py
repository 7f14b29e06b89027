"""Idle arms: a blocked straight line to the idle posture is planned around (robots.planning.idle_path) and
the controller follows the plan tick by tick, guard-checked."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from config.loader import load_cell
from config.schema import BoxObstacle, CellConfig, Pose
from robots.collision.collision_scene import CollisionScene
from robots.geometry.se3 import pose_matrix
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps
from robots.planning.cell_controller import CellController
from robots.planning.idle_path import IdlePlanning
from robots.selection.selection_result import (
    EvaluationInput,
    PredictedTrajectory,
    RobotEvaluation,
    RobotInput,
    SelectionResult,
)

SAFETY_M = 0.02


def _evaluation(rid: str, grasp: int | None) -> RobotEvaluation:
    return RobotEvaluation(
        robot_id=rid, grasp=grasp, q_grasp=None, RJ=1.0, J_bar=np.ones(6), Phi=1.0, CR=1.0, t_imp_s=5.0,
        t_transf_s=0.5, availability=0.9, Reval=1.0, dReval_dt=0.0, Q=1.0, available=True, reason=None,
    )  # fmt: skip


def _result(T_world_object: np.ndarray, r2: RobotEvaluation) -> SelectionResult:
    pred = PredictedTrajectory(
        times_s=np.array([0.0]), positions=T_world_object[None, :3, 3],
        orientations_wxyz=np.array([[1.0, 0, 0, 0]]), std=np.zeros((1, 6)), acceleration=0.0, window=4,
    )  # fmt: skip
    return SelectionResult(
        time_s=0.0, selected="R1", hold_reason=None, prediction=pred, robots={"R1": _evaluation("R1", 3), "R2": r2}
    )  # fmt: skip


def _inputs(q1: np.ndarray, q2: np.ndarray, T_obj: np.ndarray) -> EvaluationInput:
    return EvaluationInput(
        time_s=0.0,
        robots=(RobotInput("R1", q1, holding=True, grasp=3), RobotInput("R2", q2, holding=False, grasp=None)),
        trajectory=None,  # type: ignore[arg-type]  # not used by the idle planning
        active_id="R1",
        T_world_object=T_obj,
    )


def _blocked_pipe_cell() -> tuple[CellConfig, dict[str, ArmModel], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The pipe cell, the object above the pipe held by R1 (grasp 3), R2 at home; a small box put on the middle
    of R2's straight joint line from home to its idle posture (next to grasp 2).

    Returns (cell, arms, T_world_object, R1's joints, R2's start (home), R2's idle goal)."""
    base = load_cell("pipe")
    arms = {r.id: ArmModel(r, base.gripper) for r in base.robots}
    T_obj = pose_matrix((0.0, -0.05, 0.69), (1.0, 0.0, 0.0, 0.0))
    G = object_grasps(base.object)
    home = np.array(base.robots[0].home_q)
    sol = arms["R1"].ik(T_obj[None], np.linalg.inv(G[3]), home)
    assert bool(sol.reachable[0])
    q1, q2 = sol.q[0], np.array(base.robots[1].home_q)
    inp = _inputs(q1, q2, T_obj)
    res = _result(T_obj, _evaluation("R2", 2))
    goal = IdlePlanning(base, arms, CollisionScene(base)).idle_goal(inp, res, "R2")
    assert float(np.max(np.abs(goal - q2))) > 0.3  # a real move
    names = [c.name for c in arms["R2"].capsules]
    cell = base
    for _ in range(4):  # the probe changes the clearances, so maybe the posture: put it on the new line
        centre = arms["R2"].capsule_segments(((q2 + goal) / 2.0)[None])[0][names.index("link_5")].mean(axis=0)
        box = BoxObstacle(name=f"probe{_}", pose=Pose(position=tuple(centre)), size=(0.04, 0.04, 0.04))
        cell = cell.model_copy(update={"obstacles": [*cell.obstacles, box]})
        scene = CollisionScene(cell)
        goal = IdlePlanning(cell, arms, scene).idle_goal(inp, res, "R2")
        line = q2 + np.linspace(0.0, 1.0, 41)[:, None] * (goal - q2)
        if _min_distance(scene, arms["R2"], line, T_obj, q1, arms["R1"]) < SAFETY_M:
            break
    # the probes leave the start and the goal clear
    for q in (q2, goal):
        assert _min_distance(scene, arms["R2"], q[None], T_obj, q1, arms["R1"]) >= SAFETY_M
    return cell, arms, T_obj, q1, q2, goal


@pytest.fixture(scope="module")
def blocked() -> tuple[CellConfig, dict[str, ArmModel], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    return _blocked_pipe_cell()


def _min_distance(scene: CollisionScene, arm: ArmModel, Q: np.ndarray, T_obj: np.ndarray, q_other, other) -> float:
    moving = [i for i, c in enumerate(arm.capsules) if c.name != "base_link"]
    seg = arm.capsule_segments(Q)[:, moving]
    others = {"R1": (other.capsule_segments(q_other[None], jaw_width=0.06)[0], other.capsule_radii)}
    d = scene.link_distances(seg, arm.capsule_radii[moving], T_world_object=T_obj, others=others)
    return float(d.distance.min())


def test_a_blocked_straight_line_to_the_idle_posture_is_planned_around(blocked) -> None:
    cell, arms, T_obj, q1, q2, goal = blocked
    scene = CollisionScene(cell)
    line = q2 + np.linspace(0.0, 1.0, 41)[:, None] * (goal - q2)
    assert _min_distance(scene, arms["R2"], line, T_obj, q1, arms["R1"]) < SAFETY_M  # the straight line is blocked
    inp = _inputs(q1, q2, T_obj)
    out = IdlePlanning(cell, arms, scene, max_time_s=1.0).with_idle_paths(
        inp, _result(T_obj, _evaluation("R2", 2))
    )
    W = out.robots["R2"].idle_path
    assert W is not None
    assert W.shape[0] > 2
    np.testing.assert_allclose(W[0], q2, atol=1e-12)
    np.testing.assert_allclose(W[-1], goal, atol=1e-9)
    fine = np.concatenate([a + np.linspace(0.0, 1.0, 60)[:, None] * (b - a) for a, b in itertools.pairwise(W)])
    assert _min_distance(scene, arms["R2"], fine, T_obj, q1, arms["R1"]) >= SAFETY_M - 1e-4
    assert out.robots["R1"].idle_path is None  # the active arm is never given one


def test_no_idle_path_is_searched_once_the_cycles_planning_deadline_has_passed(blocked) -> None:
    """Evaluation and planning share the selection period: with the deadline spent the arm keeps its guarded
    straight line this cycle (no path), with time left it is planned around as above."""
    cell, arms, T_obj, q1, q2, _goal = blocked
    scene = CollisionScene(cell)
    planning = IdlePlanning(cell, arms, scene, max_time_s=1.0)
    inp = _inputs(q1, q2, T_obj)
    spent = planning.with_idle_paths(inp, _result(T_obj, _evaluation("R2", 2)), deadline_s=time.perf_counter())
    assert spent.robots["R2"].idle_path is None
    live = planning.with_idle_paths(
        inp, _result(T_obj, _evaluation("R2", 2)), deadline_s=time.perf_counter() + 1.0
    )
    assert live.robots["R2"].idle_path is not None


def test_the_controller_follows_the_idle_path_within_the_speed_limits(blocked) -> None:
    cell, arms, T_obj, q1, q2, goal = blocked
    scene = CollisionScene(cell)
    ctrl = CellController(cell, arms, scene)
    ctrl.resync("R1", q1)
    ctrl.resync("R2", q2)
    assert np.allclose(ctrl.T_world_object, T_obj, atol=1e-9)
    inp = _inputs(q1, q2, T_obj)
    res = IdlePlanning(cell, arms, scene, max_time_s=1.0).with_idle_paths(
        inp, _result(T_obj, _evaluation("R2", 2))
    )
    assert res.robots["R2"].idle_path is not None
    ctrl.on_selection(res, time_s=0.0)
    dt = cell.method.timing.comm_period_s
    q_prev = q2.copy()
    seen = [q_prev]
    for k in range(1, 400):
        out = ctrl.tick(k * dt, {"R1": q1, "R2": q_prev}, {"R1": "closed", "R2": "open"}, T_obj)
        q = out.commands["R2"]
        assert np.all(np.abs(q - q_prev) <= arms["R2"].v_max * dt + 1e-9)
        assert "R2" not in out.refusals
        q_prev = q
        seen.append(q)
    Q = np.array(seen)
    assert _min_distance(scene, arms["R2"], Q, T_obj, q1, arms["R1"]) >= SAFETY_M - 1e-3
    assert float(np.max(np.abs(Q[-1] - goal))) < 1e-2  # it got there (the controller's own idle target)
