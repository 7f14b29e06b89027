"""§G (beyond the paper): the per-tick cell controller, the handover state machine, idle postures and the
collision-free joint paths."""

from robots.planning.approach_path import ApproachPlanning
from robots.planning.cell_controller import CellController, ControllerError, ControllerOutput
from robots.planning.handover import Handover, HandoverPhase, TransferState
from robots.planning.idle_path import IdlePlanning
from robots.planning.idle_posture import IdlePosture, idle_posture
from robots.planning.joint_path_planner import JointPath, JointPathPlanner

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
