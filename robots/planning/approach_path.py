"""The incoming arm's collision-free joint leg of a handover APPROACH (§G, beyond the paper).

When the selection (Eq. (13)) picks a robot other than the active one, the handover's APPROACH first moves
it in joint space to the IK of its pre-grasp (the tool ``standoff`` back along the chosen face's normal, on an
IK branch that covers the straight leg to the grasp: :func:`robots.planning.arm_ik.approach_branch`). The
straight joint line there can pass within millimetres of an obstacle (the pipe), where the command guard
refuses it and the approach stalls. :func:`plan_approach` plans that leg with
:class:`~robots.planning.joint_path_planner.JointPathPlanner` against the static scene, the camera's line of
sight (for the object's pose now) and the other arms' capsules as they are now.

It costs tens of milliseconds: it runs where the evaluator runs (the selection worker process), never on the
service's command loop; the controller follows the returned waypoints tick by tick, every command still
guard-checked (the holder keeps moving with the operator meanwhile).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.geometry.se3 import pose_inverse, translation
from robots.kinematics.cube_grasps import object_grasps
from robots.planning.arm_ik import approach_branch
from robots.planning.frozen_arms import frozen_arms_of_cycle
from robots.planning.planning_budget import remaining_budget
from robots.selection.selection_result import EvaluationInput, SelectionResult

if TYPE_CHECKING:
    from robots.collision.collision_scene import CollisionScene
    from robots.kinematics.arm_model import ArmModel
    from robots.planning.joint_path_planner import JointPathPlanner

Array = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)

APPROACH_SAMPLES = 9
"""Samples of the straight leg pre-grasp → grasp that must stay on one IK branch (as in the handover)."""


def pregrasp_configuration(
    arm: ArmModel,
    T_world_object: npt.ArrayLike,
    T_object_tool: npt.ArrayLike,
    standoff_m: float,
    q_ref: npt.ArrayLike,
) -> Array | None:
    """(6,) IK of the pre-grasp [rad] on a branch that covers the straight leg to the grasp, or None.

    Args:
        T_world_object: (4, 4) the object now.
        T_object_tool: (4, 4) the chosen grasp's tool pose in the object frame.
        standoff_m: pre-grasp standoff along the face normal [m].
        q_ref: (6,) where the arm is [rad] (the nearest branch is used).
    """
    T_ot = np.asarray(T_object_tool, dtype=np.float64)
    legs = np.linspace(standoff_m, 0.0, APPROACH_SAMPLES)
    T_tool_objects = np.stack([pose_inverse(T_ot @ translation(0.0, 0.0, -d)) for d in legs])
    path = approach_branch(arm, np.asarray(T_world_object, dtype=np.float64), T_tool_objects, q_ref)
    return None if path is None else np.asarray(path[0], dtype=np.float64)


def plan_approach(
    planner: JointPathPlanner,
    *,
    q_start: npt.ArrayLike,
    T_world_object: npt.ArrayLike,
    T_object_tool: npt.ArrayLike,
    standoff_m: float,
    others: Mapping[str, tuple[Array, Array]],
    max_time_s: float | None = None,
    branch_ref: npt.ArrayLike | None = None,
    T_world_object_ref: npt.ArrayLike | None = None,
) -> Array | None:
    """(m, 6) waypoints [rad] from ``q_start`` to the pre-grasp IK, collision-free; None when none is found.

    Args:
        planner: the incoming arm's planner.
        q_start: (6,) the incoming arm's joints now [rad].
        T_world_object: (4, 4) the object now (the line of sight ends there).
        T_object_tool: (4, 4) the chosen grasp.
        standoff_m: pre-grasp standoff [m].
        others: the other arms' capsules (segments (c, 2, 3) [m], radii (c,) [m]) by robot id, as they are now.
        max_time_s: this call's planning budget [s] (None: the planner's).
        branch_ref: (6,) joints [rad] on the IK branch to approach on (None: the branch nearest ``q_start``).
        T_world_object_ref: (4, 4) the object's predicted pose where the approach meets it (the chain
            look-ahead's): the path ends at the pre-grasp there (None: at the pre-grasp of the pose now).
    """
    q0 = np.asarray(q_start, dtype=np.float64)
    q_ref = q0 if branch_ref is None else np.asarray(branch_ref, dtype=np.float64)
    T_meet = T_world_object if T_world_object_ref is None else T_world_object_ref
    q_pre = pregrasp_configuration(planner.arm, T_meet, T_object_tool, standoff_m, q_ref)
    if q_pre is None:
        return None
    path = planner.plan(q0, q_pre, others=others, T_world_object=T_world_object, max_time_s=max_time_s)
    if path is None:
        logger.info("%s: no collision-free approach to the pre-grasp found", planner.arm.robot_id)
        return None
    return np.asarray(path.waypoints, dtype=np.float64).copy()


class ApproachPlanning:
    """Adds the selected robot's :attr:`RobotEvaluation.approach_path` to a selection result (see module).

    Args:
        cell: the cell (safety distance, grasps, pre-grasp standoff).
        arms: arm models by robot id.
        scene: the collision scene (the worker's own).
        max_time_s: planning budget per call [s] (it runs inside the selection period's budget).
    """

    def __init__(
        self,
        cell: CellConfig,
        arms: Mapping[str, ArmModel],
        scene: CollisionScene,
        *,
        max_time_s: float = 0.15,
    ) -> None:
        from robots.planning.joint_path_planner import JointPathPlanner

        self._cell = cell
        self._arms = dict(arms)
        self._max_time_s = float(max_time_s)
        self._T_object_tool = object_grasps(cell.object)
        self._planners = {
            rid: JointPathPlanner(
                arm, scene, safety_distance=cell.method.collision.safety_distance, max_time_s=max_time_s
            )
            for rid, arm in self._arms.items()
        }

    def with_approach_path(
        self, inp: EvaluationInput, result: SelectionResult, *, deadline_s: float | None = None
    ) -> SelectionResult:
        """``result`` with the approach path of ``result.selected`` when it would start a transfer.

        ``deadline_s``: the ``planning_clock()`` reading by which planning must stop (the selection period's
        budget); less than ``MIN_PLANNING_TIME_S`` left → no path this cycle (the controller's straight line,
        guarded)."""
        budget = remaining_budget(deadline_s, self._max_time_s)
        if budget is None:
            return result
        rid = result.selected
        if rid is None or rid == inp.active_id or rid not in self._planners:
            return result
        robots = {r.robot_id: r for r in inp.robots}
        me = robots.get(rid)
        ev = result.robots.get(rid)
        if me is None or ev is None or ev.grasp is None or me.grasp is not None or me.holding:
            return result  # already committed to a transfer, or nothing to approach
        others = frozen_arms_of_cycle(self._arms, inp, planned_id=rid, object_size=self._cell.object.size)
        path = plan_approach(
            self._planners[rid],
            q_start=me.q,
            T_world_object=inp.T_world_object,
            T_object_tool=self._T_object_tool[ev.grasp],
            standoff_m=self._cell.object.pregrasp_standoff,
            others=others,
            max_time_s=budget,
            branch_ref=ev.branch_ref,
            T_world_object_ref=ev.branch_ref_pose,
        )
        if path is None:
            return result
        robots_out = dict(result.robots)
        robots_out[rid] = dataclasses.replace(ev, approach_path=path)
        return dataclasses.replace(result, robots=robots_out)
