"""Eq. (10)'s denominator, the scale of the collision risk CR (§III-D).

The paper writes ``CR_i = t'_imp,Ri / max_j t'_imp,Rj``: each robot's time to impact relative to the best
robot's. Here each robot has several candidate grasps, some of which cannot take the task at all
(unreachable now, at a joint limit, singular, or unable to take over in time, Eq. (9)). Until issue 11 the
evaluator took the largest t'_imp over every candidate grasp of every robot, those included: a grasp that
could never be selected set the scale whenever it stood farther from the obstacles than the others.

Two scales (``method.collision.cr_scale``):

- ``"horizon"`` (default): ``CR_i = t'_imp,Ri / T_max``. t'_imp is capped at T_max (Eq. (9)'s "no impact"
  horizon), so this is the paper's ratio whenever any robot has nothing approaching it (the usual case:
  its t'_imp is T_max). It differs when every eligible robot is approaching something: the paper's ratio then
  rises toward 1 for the robot that is merely least threatened. With one eligible robot (the active arm,
  nobody able to take over in time) its CR would be 1 all the way into the collision, its Reval would *rise*
  as it nears the obstacle (a positive dReval/dt in Eq. (12), favouring it), and the operator would read
  "CR 1.00" next to an imminent contact. An absolute scale keeps CR falling as the obstacle nears, for every
  robot, and the selection is unchanged within a cycle (every Reval is divided by the same number).
- ``"best_available"``: the paper's ratio over the robots that could take the task: the largest t'_imp
  among the candidates that pass every other test of the selection (reachable now, RJ > 0, Φ > 0,
  Av ≥ 0), CR being the last; without any (nothing can be selected this cycle and the Virtual Robot holds),
  the largest t'_imp of all candidates, so that CR still reads as something.

Either way CR ∈ [0, 1]: an ineligible candidate farther from the obstacles than every eligible one is
clipped to 1 (the selection never reads it).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = ["CR_SCALES", "impact_time_scale"]

CR_SCALES = ("horizon", "best_available")
"""The values of ``method.collision.cr_scale``."""


def impact_time_scale(candidates: Iterable[tuple[Array, BoolArray]], *, mode: str, t_max_s: float) -> float:
    """The denominator of Eq. (10) [s] (see the module docstring).

    Args:
        candidates: per robot, (t'_imp (C,) [s] of its C candidate grasps, finite, in [0, T_max]; eligible
            (C,): the candidate passes every other test of the selection). Read only for
            ``"best_available"``.
        mode: ``"horizon"`` or ``"best_available"``.
        t_max_s: T_max [s] > 0.

    Returns:
        ``t_max_s`` for ``"horizon"``; else the largest t'_imp of the eligible candidates, or of all of them
        when none is eligible (0 when no robot has a candidate).
    """
    if mode == "horizon":
        return float(t_max_s)
    if mode != "best_available":
        raise ValueError(f"cr_scale must be one of {CR_SCALES}, got {mode!r}")
    top_eligible = -1.0
    top_all = 0.0
    for t_imp, eligible in candidates:
        if t_imp.size == 0:
            continue
        top_all = max(top_all, float(np.max(t_imp)))
        if eligible.any():
            top_eligible = max(top_eligible, float(np.max(t_imp[eligible])))
    return top_eligible if top_eligible >= 0.0 else top_all
