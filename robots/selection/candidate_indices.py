"""One robot's candidate grasps after the indices (§B–D), before the choice of its best grasp (§E).

:class:`CandidateIndices` is what the evaluator's stages (robots.selection.candidate_ik → candidate_dexterity →
candidate_distances) leave per robot: for each of its C candidate grasps, RJ (Eqs. (1)–(2)), Φ (Eqs. (3)–(8)),
t'_imp and t_transf (Eq. (9)), the nearest obstacle and the Jacobian now. robots.selection.grasp_choice turns
it into the robot's :class:`~robots.selection.selection_result.RobotEvaluation`.

:func:`candidate_indices` assembles it, with Eq. (9)'s two times: t'_imp = min over the links of the impact
times from the distances now and at p_1, and t_transf estimated from the approach motion (joint distance to
the pre-grasp and the grasp at the joints' speed limits, plus the gripper's times; robots.indices
.collision_risk). A free robot must make its approach with the jaws OPEN: a grasp whose pre-grasp or grasp
configuration, jaws open, is within the safety distance of a static obstacle or the line of sight cannot be
taken over (t_transf = ∞, :func:`open_approach_clear`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import CollisionConfig, GripperConfig
from robots.indices.collision_risk import link_impact_times, transfer_times
from robots.kinematics.arm_model import ArmModel
from robots.selection.candidate_dexterity import CandidateDexterity
from robots.selection.candidate_distances import CandidateDistances
from robots.selection.candidate_ik import CandidateIk
from robots.selection.candidate_joint_limits import CandidateJointLimits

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


def open_approach_clear(d_open: Array, safety_distance_m: float) -> BoolArray:
    """(L,) whether the approach of L candidates can be made with open jaws, from ``d_open`` (2L,) [m]:
    the smallest distance of any moving capsule, gripper open, to the static obstacles and the camera's
    line of sight (fingers included) at the pre-grasp configurations (L), then at the grasp
    configurations (L) (robots.selection.candidate_distances).

    Both must be at least the safety distance: the guard refuses the approach legs otherwise (an open
    finger entering the line of sight next to the cube), so such a grasp cannot be taken over:
    t_transf = ∞ (Eq. 9).
    """
    L = d_open.shape[0] // 2
    return np.asarray((d_open[:L] >= safety_distance_m) & (d_open[L:] >= safety_distance_m), dtype=bool)


def candidate_indices(
    cand: CandidateIk,
    limits: CandidateJointLimits,
    dexterity: CandidateDexterity,
    distances: CandidateDistances | None,
    arm: ArmModel,
    *,
    is_active: bool,
    collision: CollisionConfig,
    gripper: GripperConfig,
    selection_period_s: float,
) -> CandidateIndices:
    """One robot's :class:`CandidateIndices` from its stages: ``distances`` None without live candidates;
    ``is_active``: the robot executing the task (no transfer: t_transf = 0)."""
    r, live, ok, Q_safe = cand.robot, cand.live, cand.reachable, cand.q_safe
    C = len(cand.grasps)
    q_act = Q_safe[:, 0]
    t_imp = np.zeros(C)
    dmin = np.full(C, np.inf)
    nearest: list[str | None] = [None] * C
    if live.size:
        assert distances is not None
        t_imp[live] = link_impact_times(
            distances.clearance_now, distances.clearance_next, T_s=selection_period_s, T_max=collision.t_max_s
        ).min(axis=1)
        dmin[live] = distances.min_distance_now_m
        for j, name in zip(live.tolist(), distances.nearest_now, strict=True):
            nearest[j] = name
    if is_active:
        t_transf = np.zeros(C)
    else:
        both = ok[:, -1] & ok[:, 0]
        d_open = distances.open_clearance_m if distances is not None else None
        if d_open is not None:
            # a free robot must get there with its jaws OPEN: its pre-grasp and its grasp pose before
            # closing, fingers included against the line of sight, outside every static margin
            both[live] &= open_approach_clear(d_open, collision.safety_distance)
        t_transf = transfer_times(r.q, Q_safe[:, -1], q_act, arm.v_max, collision=collision, gripper=gripper)
        t_transf = np.where(both, t_transf, np.inf)
    return CandidateIndices(
        grasps=cand.grasps,
        q_now=np.where(ok[:, 0, None], cand.q[:, 0], np.nan),
        reachable_now=ok[:, 0].copy(),
        J_bar=limits.J_bar,
        RJ=limits.RJ,
        Phi=dexterity.Phi,
        singular=dexterity.singular,
        t_imp=t_imp,
        t_transf=t_transf,
        min_distance=dmin,
        nearest=tuple(nearest),
        J_now=dexterity.J_now,
        theta_means=cand.theta_means,
    )
