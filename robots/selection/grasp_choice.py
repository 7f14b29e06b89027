"""§E–F per robot: Eqs. (9)–(11) for each candidate grasp, the robot's best grasp, and why it is unavailable.

:func:`impact_reference` is the cross-robot part of Eqs. (9)–(10): the active robot's t'_imp (Eq. (9)'s
t'_imp,Rsel) and Eq. (10)'s denominator (T_max by default, or the paper's best t'_imp among the candidates that
could take the task on every other test: ``method.collision.cr_scale``, robots.indices.impact_time_scale).
:func:`robot_evaluation` turns one robot's :class:`~robots.selection.candidate_indices.CandidateIndices`
into its :class:`~robots.selection.selection_result.RobotEvaluation`: CR (Eq. (10)), Av (Eq. (9)),
Reval = RJ·Φ·CR (Eq. (11)) per candidate, and the best grasp: the highest Reval among those that can be taken
over in time (with the time-to-trouble look-ahead: the one whose window lasts longest; with a chain plan:
the plan's grasp).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import CollisionConfig, SelectionConfig
from robots.indices.collision_risk import availability_of, collision_risk_of
from robots.indices.impact_time_scale import impact_time_scale
from robots.indices.manipulability import velocity_ellipsoid
from robots.selection.candidate_indices import CandidateIndices
from robots.selection.chain_lookahead import HandoverOption
from robots.selection.decision_function import SelectionCandidate
from robots.selection.selection_result import (
    EvaluationInput,
    ManipulabilityEllipsoid,
    RobotEvaluation,
    RobotInput,
)
from robots.selection.time_to_trouble import TroubleForecast

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class ImpactReference:
    """The cross-robot times of Eqs. (9)–(10) in one cycle."""

    t_imp_active_s: float
    """Eq. (9)'s t'_imp,Rsel [s]: the active robot's impact time (T_max when none, or held still)."""
    t_imp_top_s: float
    """Eq. (10)'s denominator [s]."""
    threatened: bool
    """Something actually approaches the active arm (t'_imp below T_max, the object not held still): only
    then does the urgency rule of Eq. (13) apply."""


def impact_reference(
    candidates: Mapping[str, CandidateIndices], inp: EvaluationInput, collision: CollisionConfig
) -> ImpactReference:
    """Eq. (10) across robots, Eq. (9) against the active robot's impact time."""
    T_max = collision.t_max_s
    active_id = inp.active_id
    t_imp_active = (
        float(candidates[active_id].t_imp[0]) if active_id is not None and active_id in candidates else T_max
    )
    # the urgency rule applies only when something actually approaches the active arm (t'_imp below the
    # horizon T_max): a low Av that only reflects a long transfer against the T_max cap is no emergency
    threatened = not inp.object_held and t_imp_active < T_max
    if inp.object_held and t_imp_active > 0.0:
        # held still, the active arm does not approach anything: no impact within the horizon (Eq. 9)
        t_imp_active = T_max
    # Eq. (10)'s denominator: T_max, or the best t'_imp of the candidates that could take the task
    # (robots.indices.impact_time_scale)
    t_imp_top = impact_time_scale(
        ((c.t_imp, eligible(c, rid == active_id, t_imp_active)) for rid, c in candidates.items()),
        mode=collision.cr_scale,
        t_max_s=T_max,
    )
    return ImpactReference(t_imp_active_s=t_imp_active, t_imp_top_s=t_imp_top, threatened=threatened)


def eligible(cand: CandidateIndices, is_active: bool, t_imp_active: float) -> BoolArray:
    """(C,) the candidates that pass every test of the selection but CR: reachable now, RJ > 0, Φ > 0 and
    able to take over in time (Av ≥ 0, Eq. (9))."""
    Av = np.array(availability_of(cand.t_transf.tolist(), t_imp_active, is_active=is_active))
    return np.asarray(cand.reachable_now & (cand.RJ > 0.0) & (cand.Phi > 0.0) & (Av >= 0.0), dtype=bool)


def robot_evaluation(
    r: RobotInput,
    cand: CandidateIndices | None,
    inp: EvaluationInput,
    impact: ImpactReference,
    selection: SelectionConfig,
    forecast: list[TroubleForecast] | None = None,
    planned: HandoverOption | None = None,
) -> RobotEvaluation:
    """Robot ``r``'s evaluation from its candidates ``cand`` (None: faulted or no free grasp) in the cycle of
    ``inp`` (the velocity ellipsoid at the object's position now); ``forecast``: its candidates' time-to-trouble
    forecasts (None: look-ahead off); ``planned``: the grasp a chain plan keeps it on."""
    if cand is None:
        why = f"faulted: {r.fault_reason or 'backend fault'}" if r.faulted else "no free grasp"
        return unavailable(r.robot_id, why)
    is_active = r.robot_id == inp.active_id
    t_imp_top, t_imp_active = impact.t_imp_top_s, impact.t_imp_active_s
    # plain floats for the C ≤ 6 candidates (a loop beats a dozen numpy calls on arrays this small)
    CR = [min(cr, 1.0) for cr in collision_risk_of(cand.t_imp.tolist(), t_imp_top)]  # Eq. (10)
    # Eq. (9); a grasp whose approach cannot be solved has no finite t_transf: Av = −1 (JSON-safe)
    t_transf = cand.t_transf.tolist()
    Av = availability_of(t_transf, t_imp_active, is_active=is_active)
    RJ, Phi = cand.RJ.tolist(), cand.Phi.tolist()
    Reval = [rj * phi * cr for rj, phi, cr in zip(RJ, Phi, CR, strict=True)]  # Eq. (11)
    # best grasp: highest Reval among those that can be taken over in time, then among all (the first on ties)
    score = [rv if av >= 0.0 else -1.0 + rv * 1e-3 for rv, av in zip(Reval, Av, strict=True)]
    if forecast is None:
        j = max(range(len(score)), key=score.__getitem__)
    else:
        # look-ahead: among the grasps that can be taken over in time, the one whose window lasts longest
        # along the extrapolated motion keeps the chain going (windows within a look-ahead step are equal)
        step = selection.lookahead_step_s
        horizon = selection.lookahead_horizon_s
        window = [
            min(f.time_s, horizon) // step if rv > 0.0 else -1.0 for f, rv in zip(forecast, Reval, strict=True)
        ]
        j = max(range(len(score)), key=lambda i: (score[i] > 0.0, window[i], score[i]))
    branch_ref = branch_ref_pose = branch_ref_time_s = None
    if planned is not None and planned.grasp in cand.grasps:
        j = cand.grasps.index(planned.grasp)  # the chain look-ahead keeps the chain going
        branch_ref, branch_ref_pose = planned.q_branch, planned.T_world_object
        branch_ref_time_s = inp.time_s + planned.meet_in_s
    reason: str | None = None
    if not cand.reachable_now[j]:
        reason = "unreachable"
    elif RJ[j] <= 0.0:
        worst = int(np.argmin(cand.J_bar[j]))
        reason = f"joint limit J{worst + 1}"
    elif Phi[j] <= 0.0:
        reason = "singularity" if cand.singular[j] else "dexterity"
    elif CR[j] <= 0.0:
        reason = f"collision with {cand.nearest[j]}"
    elif Av[j] < 0.0:
        reason = "cannot take over in time"
    ellipsoid = None
    if cand.reachable_now[j]:
        axes, radii = velocity_ellipsoid(cand.J_now[j][:3])
        center = np.asarray(inp.T_world_object, dtype=np.float64)[:3, 3].copy()
        ellipsoid = ManipulabilityEllipsoid(center=center, axes=axes, radii=radii)
    return RobotEvaluation(
        robot_id=r.robot_id,
        grasp=cand.grasps[j],
        q_grasp=cand.q_now[j] if cand.reachable_now[j] else None,
        RJ=RJ[j],
        J_bar=cand.J_bar[j],
        Phi=Phi[j],
        CR=CR[j],
        t_imp_s=float(cand.t_imp[j]),
        t_transf_s=t_transf[j] if math.isfinite(t_transf[j]) else math.inf,
        availability=Av[j],
        Reval=Reval[j] if reason is None or reason == "cannot take over in time" else 0.0,
        dReval_dt=0.0,
        Q=0.0,
        available=reason is None,
        reason=reason,
        ellipsoid=ellipsoid,
        min_distance_m=float(cand.min_distance[j]),
        nearest_obstacle=cand.nearest[j],
        time_to_trouble_s=math.inf if forecast is None else forecast[j].time_s,
        trouble=None if forecast is None else forecast[j].reason,
        branch_ref=branch_ref,
        branch_ref_pose=branch_ref_pose,
        branch_ref_time_s=branch_ref_time_s,
    )


def unavailable(robot_id: str, reason: str) -> RobotEvaluation:
    """The evaluation of a robot that is not a candidate (faulted, or no free grasp), with its reason."""
    return RobotEvaluation(
        robot_id=robot_id,
        grasp=None,
        q_grasp=None,
        RJ=0.0,
        J_bar=np.zeros(6),
        Phi=0.0,
        CR=0.0,
        t_imp_s=0.0,
        t_transf_s=float("inf"),
        availability=-1.0,
        Reval=0.0,
        dReval_dt=0.0,
        Q=0.0,
        available=False,
        reason=reason,
    )


def selection_candidate(ev: RobotEvaluation, dreval_dt: float) -> SelectionCandidate:
    """Eq. (12)'s input for a robot: its evaluation and dReval/dt [1/s] (the least-squares slope)."""
    return SelectionCandidate(
        ev.robot_id,
        ev.Reval,
        dreval_dt,
        available=ev.available,
        reason=ev.reason,
        availability=ev.availability,
        time_to_trouble_s=ev.time_to_trouble_s,
        t_transf_s=ev.t_transf_s,
    )
