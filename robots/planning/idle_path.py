"""The idle arms' collision-free joint path to their idle posture (§G, beyond the paper).

An idle arm steps toward its idle posture (:mod:`robots.planning.idle_posture`) on the straight joint line,
every command guard-checked. Around an obstacle between the arms (the pipe) that line can pass within
millimetres of it: the guard refuses the step and the idle arm stays where it is, far from its pre-grasp, so
its transfer time (Eq. 9's ``t_transf``) stays long and the next handover starts late. :class:`IdlePlanning`
plans that leg with the same :class:`~robots.planning.joint_path_planner.JointPathPlanner` as the approach
(:mod:`robots.planning.approach_path`), against the static scene, the camera's line of sight (the object's
pose now) and the other arms' capsules as they are now, and only when the straight line is blocked.

It runs where the evaluator runs (the selection worker process), never on the service's command loop; the
controller follows the returned waypoints tick by tick (:class:`~robots.planning.cell_controller.CellController`),
every command still guard-checked.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.kinematics.cube_grasps import object_grasps
from robots.planning.frozen_arms import frozen_arms_of_cycle
from robots.planning.idle_posture import idle_posture
from robots.planning.planning_budget import remaining_budget
from robots.selection.selection_result import EvaluationInput, SelectionResult

if TYPE_CHECKING:
    from robots.collision.collision_scene import CollisionScene
    from robots.kinematics.arm_model import ArmModel

Array = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)

IDLE_PLANNING_TIME_S = 0.1
"""Planning budget per idle arm and cycle [s] (the approach gets its own; both fit the worker's timeout)."""

_AT_GOAL_RAD = 1e-3
"""An idle arm this close to its idle posture (every joint) [rad] needs no path."""


class IdlePlanning:
    """Adds :attr:`RobotEvaluation.idle_path` to the idle robots of a selection result (see module).

    Args:
        cell: the cell (safety distance, grasps, standoff, idle posture parameters).
        arms: arm models by robot id.
        scene: the collision scene (the worker's own).
        max_time_s: planning budget per idle arm and call [s].
    """

    def __init__(
        self,
        cell: CellConfig,
        arms: Mapping[str, ArmModel],
        scene: CollisionScene,
        *,
        max_time_s: float = IDLE_PLANNING_TIME_S,
    ) -> None:
        from robots.planning.joint_path_planner import JointPathPlanner

        self._cell = cell
        self._arms = dict(arms)
        self._max_time_s = float(max_time_s)
        self._scene = scene
        self._T_object_tool = object_grasps(cell.object)
        self._home = {r.id: np.array(r.home_q, dtype=np.float64) for r in cell.robots}
        self._planners = {
            rid: JointPathPlanner(
                arm, scene, safety_distance=cell.method.collision.safety_distance, max_time_s=max_time_s
            )
            for rid, arm in self._arms.items()
        }

    def idle_ids(self, inp: EvaluationInput, result: SelectionResult) -> list[str]:
        """The robots that are idle this cycle: not active, not holding, not committed to a grasp, not faulted,
        and not the one selected to take the task over."""
        return [
            r.robot_id
            for r in inp.robots
            if r.robot_id != inp.active_id
            and r.robot_id != result.selected
            and not r.holding
            and r.grasp is None
            and not r.faulted
            and r.robot_id in self._planners
        ]

    def idle_goal(self, inp: EvaluationInput, result: SelectionResult, robot_id: str) -> Array:
        """(6,) the idle posture of ``robot_id`` [rad], as the controller computes it (its best grasp)."""
        robots = {r.robot_id: r for r in inp.robots}
        me = robots[robot_id]
        ev = result.robots.get(robot_id)
        g = None if ev is None else ev.grasp
        active = robots.get(inp.active_id) if inp.active_id is not None else None
        active_caps = None
        if active is not None:
            a_arm = self._arms[active.robot_id]
            jaw = self._cell.object.size if active.holding else None
            seg = np.asarray(a_arm.capsule_segments(active.q[None], jaw_width=jaw))[0]
            active_caps = (seg, np.asarray(a_arm.capsule_radii))
        planning = self._cell.method.planning
        target = idle_posture(
            self._arms[robot_id],
            T_world_object=inp.T_world_object,
            grasp=g,
            T_object_tool=None if g is None else self._T_object_tool[g],
            standoff_m=self._cell.object.pregrasp_standoff,
            q_ref=me.q,
            home_q=self._home[robot_id],
            active=active_caps,
            scene=self._scene,
            backoff_factors=planning.idle_backoff_factors,
            wanted_clearance_m=planning.idle_wanted_clearance,
        )
        return np.asarray(target.q, dtype=np.float64)

    def with_idle_paths(
        self, inp: EvaluationInput, result: SelectionResult, *, deadline_s: float | None = None
    ) -> SelectionResult:
        """``result`` with an ``idle_path`` for every idle robot whose straight line to its posture is blocked.

        ``deadline_s``: the ``planning_clock()`` reading by which planning must stop (see
        :func:`~robots.planning.planning_budget.remaining_budget`); an arm left without budget keeps its
        straight line this cycle."""
        robots = {r.robot_id: r for r in inp.robots}
        out = dict(result.robots)
        changed = False
        for rid in self.idle_ids(inp, result):
            ev = result.robots.get(rid)
            if ev is None:
                continue
            budget = remaining_budget(deadline_s, self._max_time_s)
            if budget is None:  # before the idle posture's IK and the capsules: nothing would use them
                logger.debug("%s: no planning time left this cycle", rid)
                continue
            me = robots[rid]
            goal = self.idle_goal(inp, result, rid)
            if float(np.max(np.abs(goal - me.q))) <= _AT_GOAL_RAD:
                continue
            others = frozen_arms_of_cycle(self._arms, inp, planned_id=rid, object_size=self._cell.object.size)
            path = self._planners[rid].plan(
                me.q, goal, others=others, T_world_object=inp.T_world_object, max_time_s=budget
            )
            if path is None:
                logger.info("%s: no collision-free path to its idle posture found", rid)
                continue
            if path.is_straight:
                continue  # the controller's straight line is free
            out[rid] = dataclasses.replace(ev, idle_path=np.asarray(path.waypoints, dtype=np.float64).copy())
            changed = True
        return dataclasses.replace(result, robots=out) if changed else result
