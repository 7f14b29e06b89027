"""The algorithm core the service drives, built from the cell in one call: :func:`load_core`.

The service never reaches into the core beyond these objects: the arm models (IK for the reach check), the
collision scene (moveable obstacles), the evaluator (one selection cycle, §III–IV) and the cell controller
(the handover state machine and guarded joint commands, §G). Each is imported lazily so that the service can
report a missing piece (and hold) instead of failing to start.
"""

from __future__ import annotations

import importlib
import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]


class CoreUnavailableError(RuntimeError):
    """A piece of the algorithm core could not be loaded; ``missing`` names it."""

    def __init__(self, missing: str, cause: BaseException) -> None:
        super().__init__(f"algorithm core not loaded: {missing}: {cause}")
        self.missing = missing


@dataclass(frozen=True)
class Core:
    """The loaded core."""

    arms: dict[str, Any]
    """robot id → ``ArmModel``."""
    scene: Any
    """``CollisionScene``."""
    evaluator: Any
    """``Evaluator``: ``evaluate(EvaluationInput) -> SelectionResult``; None when it runs in a worker process
    (:class:`server.runtime.selection_worker.SelectionWorker` builds its own)."""
    selection_scene: Any
    """The ``CollisionScene`` of the evaluator and the planners when they run in a thread of this process: a
    second one, never :attr:`scene`. A query mutates the scene's coal objects (the link capsule's size, the
    request, the result), so the selection thread and the command tick's guard must not share them; every
    obstacle move goes to both. None with a worker process (it builds its own)."""
    controller: Any
    """``CellController``: ``tick(...) -> ControllerOutput``, ``on_selection``, ``hold``, ``resume``."""
    T_tool_object: Array
    """(n, 4, 4) the object in the tool frame for each grasp (``robots.kinematics.cube_grasps.object_grasps``:
    faces +x, −x, +y, −y, +z, −z at 0°, then the cell's further jaw angles)."""


def _import(module: str, name: str) -> Any:
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise CoreUnavailableError(f"{module}.{name}", e) from e


def load_core(cell: CellConfig, *, evaluator: bool = True) -> Core:
    """Build every core object for ``cell``; raise :class:`CoreUnavailableError` when one has not landed.

    ``evaluator=False`` leaves :attr:`Core.evaluator` None (the selection runs in a worker process). The
    controller takes its handover and idle-posture parameters from ``cell.method.planning``.
    """
    from robots.geometry.se3 import pose_inverse

    arm_model = _import("robots.kinematics.arm_model", "ArmModel")
    object_grasps = _import("robots.kinematics.cube_grasps", "object_grasps")
    collision_scene = _import("robots.collision.collision_scene", "CollisionScene")
    evaluator_cls = _import("robots.selection.evaluator", "Evaluator")
    controller_cls = _import("robots.planning.cell_controller", "CellController")
    arms = {r.id: arm_model(r, cell.gripper) for r in cell.robots}
    scene = collision_scene(cell)
    selection_scene = collision_scene(cell) if evaluator else None
    _import("robots.compiled", "warm_up")()  # the first cycle and tick do not compile (robots/compiled.py)
    return Core(
        arms=arms,
        scene=scene,
        evaluator=evaluator_cls(cell, arms, selection_scene) if evaluator else None,
        selection_scene=selection_scene,
        controller=controller_cls(cell, arms, scene, approach_speed_mps=cell.method.planning.approach_speed),
        T_tool_object=pose_inverse(np.asarray(object_grasps(cell.object), dtype=np.float64)),
    )
