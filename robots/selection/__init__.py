"""§IV: the per-cycle evaluation of every arm (Eqs. 1–13, :class:`Evaluator`) and its input and result.

``Evaluator`` is imported on first use: the service's processes import the light input and result types
first (the selection worker before it lowers its priority), the evaluator pulls in the whole core.
"""

from typing import TYPE_CHECKING

from robots.selection.selection_result import (
    EvaluationInput,
    OperatorTrajectory,
    RobotEvaluation,
    RobotInput,
    SelectionResult,
)

if TYPE_CHECKING:
    from robots.selection.evaluator import Evaluator


def __getattr__(name: str) -> object:
    if name == "Evaluator":
        from robots.selection.evaluator import Evaluator

        return Evaluator
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "EvaluationInput",
    "Evaluator",
    "OperatorTrajectory",
    "RobotEvaluation",
    "RobotInput",
    "SelectionResult",
]
