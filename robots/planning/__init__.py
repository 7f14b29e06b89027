"""§G (beyond the paper): the per-tick cell controller, the handover state machine, idle postures and the
collision-free joint paths.

The public names load on first use (PEP 562): the command guard imports this package's braking rule
(``robots.planning.joint_acceleration``), and the cell controller imports the guard, so an eager import here
would make the two packages import each other.
"""

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from robots.planning.approach_path import ApproachPlanning
    from robots.planning.cell_controller import CellController, ControllerError, ControllerOutput
    from robots.planning.handover import Handover, HandoverPhase, TransferState
    from robots.planning.idle_path import IdlePlanning
    from robots.planning.idle_posture import IdlePosture, idle_posture
    from robots.planning.joint_path_planner import JointPath, JointPathPlanner

_WHERE = {
    "ApproachPlanning": "approach_path",
    "CellController": "cell_controller",
    "ControllerError": "cell_controller",
    "ControllerOutput": "cell_controller",
    "Handover": "handover",
    "HandoverPhase": "handover",
    "TransferState": "handover",
    "IdlePlanning": "idle_path",
    "IdlePosture": "idle_posture",
    "idle_posture": "idle_posture",
    "JointPath": "joint_path_planner",
    "JointPathPlanner": "joint_path_planner",
}


def __getattr__(name: str) -> object:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(f"robots.planning.{module}"), name)


__all__ = [
    "ApproachPlanning",
    "CellController",
    "ControllerError",
    "ControllerOutput",
    "Handover",
    "HandoverPhase",
    "IdlePlanning",
    "IdlePosture",
    "JointPath",
    "JointPathPlanner",
    "TransferState",
    "idle_posture",
]
