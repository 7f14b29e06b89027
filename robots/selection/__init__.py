"""§IV: the per-cycle evaluation of every arm (Eqs. 1–13, :class:`Evaluator`) and its input and result."""

from robots.selection.evaluator import Evaluator
from robots.selection.selection_result import (
    EvaluationInput,
    OperatorTrajectory,
    RobotEvaluation,
    RobotInput,
    SelectionResult,
)

__all__ = [
    "EvaluationInput",
    "Evaluator",
    "OperatorTrajectory",
    "RobotEvaluation",
    "RobotInput",
    "SelectionResult",
]
