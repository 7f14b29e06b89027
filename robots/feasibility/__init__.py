"""The feasibility oracle (issue 11, item 7): how far along a task can chained handovers go?

Per arm and grasp, sampled densely along a task (:mod:`.task_path`), the windows where the arm can hold the
object on one continuous IK branch, and inside them where it can grasp or release it (:mod:`.arm_windows`,
:mod:`.branch_tracks`); then a chain search over those windows with the cell's handover durations
(:mod:`.handover_timing`, :mod:`.chain_search`). It uses the project's own IK (``ArmModel``'s OPW), scene
(``CollisionScene``) and the guard's margins, so the oracle and the service agree on what an arm can do.
"""

from robots.feasibility.chain_search import ChainResult, chain_search
from robots.feasibility.feasibility_report import (
    FeasibilityReport,
    TaskGeometry,
    feasibility,
    max_feasible_rate,
    report_at,
    sample_task,
)
from robots.feasibility.handover_timing import HandoverTiming
from robots.feasibility.task_path import OrbitTask, PathTask, RotationTask, TaskPath, TimedPathTask, named_task

__all__ = [
    "ChainResult",
    "FeasibilityReport",
    "HandoverTiming",
    "OrbitTask",
    "PathTask",
    "RotationTask",
    "TaskGeometry",
    "TaskPath",
    "TimedPathTask",
    "chain_search",
    "feasibility",
    "max_feasible_rate",
    "named_task",
    "report_at",
    "sample_task",
]
