"""The evaluator's look-ahead (beyond the paper): time-to-trouble forecasts and the chain look-ahead's plans.

Two look-aheads extend Eq. (13)'s choice along the operator's motion extrapolated past the horizon
(robots.prediction.motion_extrapolation):

- the time to trouble (robots.selection.time_to_trouble): per robot and candidate grasp how long it can go on
  (the active robot) or how long its grasp window lasts (the others), :meth:`LookaheadPlans.forecasts`;
- the chain look-ahead (robots.selection.chain_lookahead): a plan of the handovers that keep the task going,
  made after a cycle's result is sent (:meth:`LookaheadPlans.refresh`, tens of milliseconds) and followed by
  the next cycle (:meth:`LookaheadPlans.decide`), with the operator speed scale it was planned for.

:class:`LookaheadPlans` keeps the plan between cycles; the evaluator calls it at four points of a cycle
(:meth:`~LookaheadPlans.plan_for`, :meth:`~LookaheadPlans.forecasts`, :meth:`~LookaheadPlans.decide`,
:meth:`~LookaheadPlans.end_cycle`), the selection worker :meth:`refresh` / :meth:`keep` / :meth:`drop` through
the evaluator's methods of the same names.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.kinematics.arm_model import ArmModel
from robots.prediction.motion_extrapolation import extrapolate_motion
from robots.selection.candidate_indices import CandidateIndices
from robots.selection.chain_lookahead import ArmState, ChainLookahead, ChainPlan, HandoverOption, PlanCutShortError
from robots.selection.decision_function import Selection, SelectionCandidate, operator_speed_scale
from robots.selection.selection_result import EvaluationInput, RobotEvaluation
from robots.selection.time_to_trouble import TroubleForecast, time_to_trouble

Array = npt.NDArray[np.float64]

Situation = tuple[str | None, int | None]
"""What a plan is for: (the active robot, its grasp)."""


@dataclass(frozen=True, slots=True)
class HeldPlan:
    """A plan made by :meth:`LookaheadPlans.refresh`, for the next cycle."""

    key: Situation
    """(active robot, its grasp) it was made for."""
    time_s: float
    """The cycle it was made from [s]."""
    plan: ChainPlan
    speed_scale: float
    """The operator speed scale it plans for (absolute)."""


@dataclass(frozen=True, slots=True)
class PlanRequest:
    """What :meth:`LookaheadPlans.refresh` needs to plan after a cycle (the arguments of ChainLookahead.plan)."""

    key: Situation
    """The situation of the cycle it comes from."""
    time_s: float
    """That cycle's time [s]."""
    speed_scale: float
    """That cycle's operator speed scale (the plan's scale is relative to it)."""
    kwargs: dict[str, Any]
    """The keyword arguments of :meth:`ChainLookahead.plan`."""


PREDICTED_TROUBLE = ("singularity", "dexterity")
"""An active robot unavailable for these reasons is unavailable along its predicted poses, not at its pose now:
under a plan it may carry the object on to its limit (:func:`follow_plan`)."""

NO_OVERRIDE = ("collision", "faulted")
"""A robot whose evaluation says this is never handed the object on the chain look-ahead's word (the plan
does not see the other arms' and dynamic obstacles' motion, nor faults)."""


def means_moving(T_means: Array, times_s: Array) -> bool:
    """The predicted means (k+1, 4, 4) at ``times_s`` [s] move at least 0.1 mm/s or turn ~1 mrad/s."""
    span_s = float(times_s[-1] - times_s[0])
    moved_m = float(np.linalg.norm(T_means[-1, :3, 3] - T_means[0, :3, 3]))
    turned = float(np.abs(T_means[-1, :3, :3] - T_means[0, :3, :3]).max())
    return not (moved_m < 1e-4 * span_s and turned < 1e-3 * span_s)


def transfer_under_way(inp: EvaluationInput) -> bool:
    """Another robot than the active one is committed to a grasp (approaching, holding or retreating)."""
    return any(r.grasp is not None for r in inp.robots if r.robot_id != inp.active_id)


def planned_grasps(plan: ChainPlan | None) -> dict[str, HandoverOption]:
    """Per robot the grasp a plan keeps it on: the transfers it allows, and its handover now."""
    if plan is None:
        return {}
    out = dict(plan.allowed)
    if plan.handover is not None:
        out[plan.handover.robot_id] = plan.handover
    return out


class LookaheadPlans:
    """The look-ahead state of one evaluator: the plan for the next cycle and the operator speed scale."""

    def __init__(self, cell: CellConfig, arms: dict[str, ArmModel], T_tool_object: Array) -> None:
        """``T_tool_object``: (n, 4, 4) the object in the tool frame, per grasp (the inverse of
        ``object_grasps``)."""
        self._cell = cell
        self._arms = arms
        self._T_tool_object = T_tool_object
        s = cell.method.selection
        self._T_s = cell.method.timing.selection_period_s
        self.chain = (
            ChainLookahead(cell, arms, margin_s=s.lookahead_margin_s)
            if s.chain_horizon_s > 0.0 and s.lookahead_step_s > 0.0
            else None
        )
        """The chain look-ahead (robots.selection.chain_lookahead); None when off."""
        self.last_plan: ChainPlan | None = None
        """The chain look-ahead's plan the last cycle followed (None: none applied)."""
        self.speed_scale = 1.0
        """The operator speed scale of the last cycle (robots.selection.decision_function.operator_speed_scale)."""
        self._plan: HeldPlan | None = None
        self._planning = False
        self._last_situation: Situation | None = None
        """The caller refreshes the plan every cycle (:meth:`refresh`): a new hold waits for its plan."""
        self._request: PlanRequest | None = None

    # -- the selection worker, after a cycle's result is sent ---------------------------------------------------

    def refresh(self, should_stop: Callable[[], bool] | None = None) -> ChainPlan | None:
        """Make the chain look-ahead's plan from the cycle just evaluated, for the next cycle (None: no plan
        applies, or ``should_stop()`` cut it short: the last plan then stays as with :meth:`keep`). See
        :meth:`robots.selection.evaluator.Evaluator.refresh_plan`."""
        self._planning = self.chain is not None
        req, self._request = self._request, None
        if req is None or self.chain is None:
            self._plan = None
            return None
        try:
            plan = self.chain.plan(**req.kwargs, should_stop=should_stop)
        except PlanCutShortError:
            return None
        self._plan = HeldPlan(req.key, req.time_s, plan, req.speed_scale * plan.speed_scale)
        return plan

    def keep(self) -> None:
        """No new plan this cycle: the next one follows the last plan if it is still for its situation and at
        most 2.5 periods old (:meth:`plan_for`), else none."""
        self._request = None

    def drop(self) -> None:
        """No plan for the next cycle (the caller had no time to make it): that cycle decides without one."""
        self._request = None
        self._plan = None

    # -- a cycle -----------------------------------------------------------------------------------------------

    def plan_for(self, inp: EvaluationInput) -> ChainPlan | None:
        """The plan :meth:`refresh` made after the previous cycle, if it is for this situation: the same arm
        holding with the same grasp, no transfer under way, the object moving, at most 2.5 periods old.
        Remembered as :attr:`last_plan`."""
        held = self._plan
        fits = (
            held is not None
            and self.chain is not None
            and held.key == self.situation(inp)
            and 0.0 <= inp.time_s - held.time_s <= 2.5 * self._T_s
        )
        self.last_plan = held.plan if fits and held is not None else None
        return self.last_plan

    def situation(self, inp: EvaluationInput) -> Situation | None:
        """What a plan is for: (active robot, its grasp); None when no plan applies (held still, a transfer
        under way, nobody holding alone)."""
        if inp.object_held or inp.active_id is None or transfer_under_way(inp):
            return None
        active = next((r for r in inp.robots if r.robot_id == inp.active_id), None)
        if active is None or active.faulted or active.grasp is None or not active.holding:
            return None
        return (active.robot_id, active.grasp)

    def forecasts(
        self,
        inp: EvaluationInput,
        candidates: dict[str, CandidateIndices],
        T_means: Array,
        times_s: Array,
    ) -> dict[str, list[TroubleForecast]]:
        """Per robot, one :class:`TroubleForecast` per candidate grasp (:mod:`robots.selection.time_to_trouble`):
        the active robot's time to trouble, the others' grasp windows, along the predicted means (``T_means``
        (k+1, 4, 4) at ``times_s`` [s]) extrapolated (:mod:`robots.prediction.motion_extrapolation`). Empty when
        the look-ahead is off, the object is held still or does not move."""
        c = self._cell.method.selection
        if c.lookahead_horizon_s <= 0.0 or inp.object_held or T_means.shape[0] < 2:
            return {}
        if not means_moving(T_means, times_s):
            return {}
        times = np.arange(1, int(c.lookahead_horizon_s / c.lookahead_step_s) + 1) * c.lookahead_step_s
        poses = extrapolate_motion(T_means[:, :3, 3], T_means[:, :3, :3], times_s, times)
        dex = self._cell.method.dexterity
        out: dict[str, list[TroubleForecast]] = {}
        robots = {r.robot_id: r for r in inp.robots}
        for rid, cand in candidates.items():
            r = robots[rid]
            rows = [j for j in range(len(cand.grasps)) if bool(cand.reachable_now[j])]
            forecasts = [TroubleForecast(0.0, "unreachable")] * len(cand.grasps)
            if rows:
                # the active robot from its measured joints; another from its IK at the object's pose now
                q_start = np.stack([r.q if rid == inp.active_id else cand.q_now[j] for j in rows])
                got = time_to_trouble(
                    self._arms[rid],
                    self._T_tool_object[[cand.grasps[j] for j in rows]],
                    q_start,
                    poses,
                    times,
                    sigma_threshold=dex.sigma_threshold,
                    characteristic_length_m=dex.characteristic_length,
                )
                for j, f in zip(rows, got, strict=True):
                    forecasts[j] = f
            out[rid] = forecasts
        return out

    def decide(
        self,
        selection: Selection,
        plan: ChainPlan | None,
        inp: EvaluationInput,
        sel_candidates: list[SelectionCandidate],
        evaluations: dict[str, RobotEvaluation],
        T_means: Array,
        times_s: Array,
    ) -> Selection:
        """Eq. (13)'s ``selection`` under the look-ahead, and this cycle's operator speed scale
        (:attr:`speed_scale`): the plan's when one applies (:func:`follow_plan`, ``evaluations`` updated in
        place); unchanged while a transfer is under way; on the first cycle of a new hold (its plan comes with
        the next cycle) no transfer starts blind; else the time-to-trouble rule
        (robots.selection.decision_function.operator_speed_scale)."""
        s = self._cell.method.selection
        if plan is not None:
            assert self._plan is not None
            selection = follow_plan(
                plan, selection, evaluations, inp.active_id, inp.time_s, plan_age_s=inp.time_s - self._plan.time_s,
                T_s=self._T_s,
            )  # fmt: skip
            self.speed_scale = min(1.0, max(s.min_operator_speed_scale, self._plan.speed_scale))
        elif self.chain is not None and transfer_under_way(inp):
            pass  # the speed the chain was planned for holds until the handover is over
        elif (
            self._planning
            and self.situation(inp) is not None
            and self.situation(inp) != self._last_situation
            and means_moving(T_means, times_s)
        ):
            # the first cycle of a new hold: its plan comes with the next cycle; no transfer starts blind
            # (the plan would check that the incoming arm can grasp and this one release), unless the active
            # arm cannot go on at all
            act = evaluations.get(inp.active_id) if inp.active_id is not None else None
            if selection.selected not in (None, inp.active_id) and act is not None and act.available:
                selection = dataclasses.replace(selection, selected=inp.active_id, urgent=False)
        else:
            self.speed_scale = operator_speed_scale(
                sel_candidates,
                active_id=inp.active_id,
                margin_s=s.lookahead_margin_s,
                previous=self.speed_scale,
                minimum=s.min_operator_speed_scale,
            )
        return selection

    def end_cycle(
        self, inp: EvaluationInput, candidates: dict[str, CandidateIndices], T_means: Array, times_s: Array
    ) -> None:
        """Remember what :meth:`refresh` needs to plan after this cycle, and this cycle's situation."""
        self._request = self._plan_request(inp, candidates, T_means, times_s)
        self._last_situation = self.situation(inp)

    def _plan_request(
        self, inp: EvaluationInput, candidates: dict[str, CandidateIndices], T_means: Array, times_s: Array
    ) -> PlanRequest | None:
        """What :meth:`refresh` needs to plan over the extrapolated motion, or None: off, the object held
        still or not moving, no arm holding it alone, or a transfer under way."""
        c = self._cell.method.selection
        key = self.situation(inp)
        if self.chain is None or key is None or T_means.shape[0] < 2 or not means_moving(T_means, times_s):
            return None  # (a transfer under way: the handover code follows it to its end)
        robots = {r.robot_id: r for r in inp.robots}
        active = robots[key[0]] if key[0] is not None else None
        assert active is not None
        assert active.grasp is not None
        n = int(c.chain_horizon_s / c.lookahead_step_s)
        times = np.arange(1, n + 1) * c.lookahead_step_s
        poses = np.concatenate(
            [np.asarray(inp.T_world_object, dtype=np.float64)[None],
             extrapolate_motion(T_means[:, :3, 3], T_means[:, :3, :3], times_s, times)]
        )  # fmt: skip
        others = [
            ArmState(rid, np.asarray(robots[rid].q, dtype=np.float64), tuple(cand.grasps))
            for rid, cand in candidates.items()
            if rid != active.robot_id and not robots[rid].faulted and cand.grasps
        ]
        n_grasps = self._T_tool_object.shape[0]
        kwargs: dict[str, Any] = dict(
            poses=poses,
            step_s=c.lookahead_step_s,
            active=ArmState(
                active.robot_id,
                np.asarray(active.q, dtype=np.float64),
                (active.grasp, *(g for g in range(n_grasps) if g != active.grasp)),
            ),
            others=others,
            previous_scale=self.speed_scale,
            min_scale=c.min_operator_speed_scale,
            fine_samples=min(n + 1, int(c.chain_fine_horizon_s / c.lookahead_step_s) + 1),
        )
        return PlanRequest(key, inp.time_s, self.speed_scale, kwargs)


def follow_plan(
    plan: ChainPlan,
    selection: Selection,
    evaluations: dict[str, RobotEvaluation],
    active_id: str | None,
    time_s: float,
    *,
    plan_age_s: float,
    T_s: float,
) -> Selection:
    """Eq. (13)'s ``selection`` under the chain look-ahead's plan (module doc of
    :mod:`robots.selection.chain_lookahead`): its handover now when waiting would lose reach, unless the
    incoming arm's own evaluation sees a collision; a transfer Eq. (13) asks for only where the plan allows
    it (else the active arm, when it is available, keeps the object). ``evaluations`` is updated in place.

    **Up to the limit, not a horizon before it** ("hold only when the target cannot be followed at all",
    issue 11 item 5): when Eq. (13) finds no robot because the active one's Φ or RJ fall to 0 *along the
    prediction* (its reason "singularity" / "dexterity": a predicted pose within k·T_s is singular or at a
    limit) and no other arm can take over, the active arm keeps the object while the plan's own test of the
    poses ahead (the oracle's hold test: limits, σ_min against the guard's threshold, clearance, one IK
    branch) still passes one period ``T_s`` beyond this cycle (``plan.hold_s`` from the plan's cycle,
    ``plan_age_s`` ago). The object then stops at the last pose the arm can hold, about one plan step
    (``lookahead_step_s``) before its limit, instead of k·T_s (0.72 s of motion) before it; every command is
    still the guard's to check. A collision, a fault or an unreachable pose now still holds at once."""
    h = plan.handover
    if h is not None:
        ev = evaluations.get(h.robot_id)
        if ev is not None and ev.grasp == h.grasp and not (ev.reason or "").startswith(NO_OVERRIDE):
            if not ev.available:
                # the evaluator's indices are on the branch nearest the arm; the plan found this grasp
                # reachable, clear and away from singularities and limits on another branch (its approach
                # goes there: branch_ref), with the oracle's tests
                evaluations[h.robot_id] = dataclasses.replace(
                    ev, available=True, reason=None, q_grasp=h.q_branch, branch_ref=h.q_branch,
                    branch_ref_pose=h.T_world_object, branch_ref_time_s=time_s + h.meet_in_s,
                )  # fmt: skip
            return dataclasses.replace(selection, selected=h.robot_id, hold_reason=None, urgent=True)
    chosen = selection.selected
    if chosen is None and active_id is not None:
        act = evaluations.get(active_id)
        if (
            act is not None
            and act.reason in PREDICTED_TROUBLE
            and plan.hold_s - plan_age_s > T_s
            and not any(ev.available for rid, ev in evaluations.items() if rid != active_id)
        ):
            return dataclasses.replace(selection, selected=active_id, hold_reason=None, urgent=False)
        return selection
    if chosen == active_id or chosen in plan.allowed:
        return selection
    act = evaluations.get(active_id) if active_id is not None else None
    if act is not None and act.available:
        return dataclasses.replace(selection, selected=active_id, hold_reason=None, urgent=False)
    return selection
