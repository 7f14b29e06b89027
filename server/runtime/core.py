"""The algorithm core the service drives, built from the cell in one place: :func:`build_core`.

The service never reaches into the core beyond these objects: the arm models (IK for the reach check), the
collision scene (moveable obstacles), the cell controller (the handover state machine and guarded joint
commands, §G) and, when the selection runs in this process, the :class:`SelectionCore` (one selection cycle,
§III–IV, and the approach and idle planning after it). The selection worker process builds its
:class:`SelectionCore` with the same :func:`build_selection_core`.

The core was once imported by name (``importlib``) so that the service could run held before the core had
landed; every piece is in the package now, so the imports are plain and the fields typed (importing them costs
the service process about 0.3 s, which it spends anyway when it builds the core at construction).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.collision.collision_scene import CollisionScene
from robots.compiled import warm_up
from robots.geometry.se3 import pose_inverse
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps
from robots.planning.approach_path import ApproachPlanning
from robots.planning.cell_controller import CellController
from robots.planning.idle_path import IdlePlanning
from robots.planning.planning_budget import deadline_in
from robots.selection.evaluator import Evaluator
from robots.selection.selection_result import EvaluationInput, SelectionResult

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

PLANNING_DEADLINE_FRACTION = 0.7
"""Evaluation, approach and idle planning of one cycle end within this fraction of T_s from the request [1];
the rest of the period covers the IPC and the service's own handling of the result."""


@dataclass(frozen=True)
class SelectionCore:
    """One selection cycle's objects: the evaluator and the planners that complete its result, on one scene."""

    evaluator: Evaluator
    """Eqs. (1)–(13): ``evaluate(EvaluationInput) -> SelectionResult``; keeps state across cycles."""
    approach: ApproachPlanning
    """The selected robot's collision-free leg to its pre-grasp."""
    idle: IdlePlanning
    """The idle robots' paths to their waiting postures."""
    scene: CollisionScene
    """The scene the three query (never the command tick's: a query mutates its coal objects)."""

    def evaluate_and_plan(self, inp: EvaluationInput, *, selection_period_s: float) -> SelectionResult:
        """The evaluation (Eqs. 1–13), then the selected robot's approach path and the idle robots' paths, all
        within ``PLANNING_DEADLINE_FRACTION`` of the period (in the worker process or a service thread)."""
        deadline_s = deadline_in(PLANNING_DEADLINE_FRACTION * selection_period_s)
        result = self.approach.with_approach_path(inp, self.evaluator.evaluate(inp), deadline_s=deadline_s)
        return self.idle.with_idle_paths(inp, result, deadline_s=deadline_s)


@dataclass(frozen=True)
class Core:
    """The built core."""

    arms: dict[str, ArmModel]
    """robot id → arm model."""
    scene: CollisionScene
    """The command tick's scene (the controller's guard and planners)."""
    controller: CellController
    """``tick(...) -> ControllerOutput``, ``on_selection``, ``hold``, ``resume``."""
    T_tool_object: Array
    """(n, 4, 4) the object in the tool frame for each grasp (``robots.kinematics.cube_grasps.object_grasps``:
    faces +x, −x, +y, −y, +z, −z at 0°, then the cell's further jaw angles)."""
    selection: SelectionCore | None
    """The selection when it runs in a thread of this process, on a second scene (never :attr:`scene`: a query
    mutates the scene's coal objects, so the selection thread and the command tick's guard must not share
    them; every obstacle move goes to both). None with a worker process (it builds its own)."""

    @property
    def evaluator(self) -> Evaluator | None:
        """The in-process evaluator (None with a worker process)."""
        return self.selection.evaluator if self.selection is not None else None

    @property
    def selection_scene(self) -> CollisionScene | None:
        """The in-process selection's scene (None with a worker process)."""
        return self.selection.scene if self.selection is not None else None


def build_arms(cell: CellConfig) -> dict[str, ArmModel]:
    """robot id → :class:`ArmModel` of every robot of ``cell``."""
    return {r.id: ArmModel(r, cell.gripper) for r in cell.robots}


def build_selection_core(cell: CellConfig, arms: Mapping[str, ArmModel] | None = None) -> SelectionCore:
    """The evaluator and the planners on a scene of their own (the worker process's, or a service thread's)."""
    arms = dict(arms) if arms is not None else build_arms(cell)
    scene = CollisionScene(cell)
    return SelectionCore(
        evaluator=Evaluator(cell, arms, scene),
        approach=ApproachPlanning(cell, arms, scene),
        idle=IdlePlanning(cell, arms, scene),
        scene=scene,
    )


def build_core(cell: CellConfig, *, selection: bool = True) -> Core:
    """Build every core object for ``cell`` and warm the compiled kernels up (the first cycle and tick do not
    compile: robots/compiled.py).

    ``selection=False`` leaves :attr:`Core.selection` None (the selection runs in a worker process). The
    controller takes its handover and idle-posture parameters from ``cell.method.planning``.
    """
    arms = build_arms(cell)
    scene = CollisionScene(cell)
    selection_core = build_selection_core(cell, arms) if selection else None
    warm_up()
    return Core(
        arms=arms,
        scene=scene,
        controller=CellController(cell, arms, scene, approach_speed_mps=cell.method.planning.approach_speed),
        T_tool_object=pose_inverse(np.asarray(object_grasps(cell.object), dtype=np.float64)),
        selection=selection_core,
    )
