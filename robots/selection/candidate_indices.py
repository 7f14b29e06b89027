"""One robot's candidate grasps after the indices (§B–D), before the choice of its best grasp (§E).

:class:`CandidateIndices` is what the evaluator's stages (robots.selection.candidate_ik → candidate_dexterity →
candidate_distances) leave per robot: for each of its C candidate grasps, RJ (Eqs. (1)–(2)), Φ (Eqs. (3)–(8)),
t'_imp and t_transf (Eq. (9)), the nearest obstacle and the Jacobian now. robots.selection.grasp_choice turns
it into the robot's :class:`~robots.selection.selection_result.RobotEvaluation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class CandidateIndices:
    """One robot's C candidate grasps after steps 2–5 of a cycle (robots.selection.evaluator)."""

    grasps: tuple[int, ...]
    """(C,) the candidate grasps (indices into ``object_grasps``)."""
    q_now: Array
    """(C, 6) [rad] the joints holding the object where it is now on each grasp; NaN where unreachable."""
    reachable_now: BoolArray
    """(C,) the object's pose now is reachable on the candidate's branch."""
    J_bar: Array
    """(C, 6) the per-joint limit index J̄ (Eq. (1)) of the worst step."""
    RJ: Array
    """(C,) RJ (Eq. (2))."""
    Phi: Array
    """(C,) Φ (Eq. (8)); 0 where the object is unreachable now."""
    singular: BoolArray
    """(C,) Φ = 0 because of the singularity guard (σ_min below the threshold)."""
    t_imp: Array
    """(C,) t'_imp [s] (Eq. (9)'s impact time, robots.indices.collision_risk); 0 where unreachable now."""
    t_transf: Array
    """(C,) t_transf [s] (Eq. (9)); 0 for the active robot, inf where the approach cannot be made."""
    min_distance: Array
    """(C,) [m] the smallest link distance now, before the margins; inf where unreachable."""
    nearest: tuple[str | None, ...]
    """(C,) the nearest obstacle now (an obstacle, ``line_of_sight`` or a robot id); None where unreachable."""
    J_now: Array
    """(C, 6, 6) the object Jacobian now (rows v then ω, world-aligned, at the object origin)."""
    theta_means: Array
    """(C, k+1, 6) [rad] the joints along the predicted means (NaN where unreachable): point 0 now."""
