"""The per-cycle entry point of §III–IV: every robot on every free grasp, the indices, Q and Rsel.

One :class:`Evaluator` per service. Every selection period T_s the service calls :meth:`Evaluator.evaluate`
with the arms' measured joints, who holds the object with which grasp, and the operator's recent object
trajectory; it returns a :class:`~robots.selection.selection_result.SelectionResult`.

Per cycle (EQUATIONS.md §A–F):

1. §A: predict the operator's trajectory k steps ahead, each point a distribution Ω(p_i, d_i). Point 0 is
   where the object is now (the holding arm's pose, d_0 = 0); points 1..k are the prediction.
2. For each robot, its candidate grasps: the active robot its current grasp, every other robot every free
   grasp. A first batched IK per robot solves, for every candidate, the object now, the k predicted means and
   the pre-grasp (every branch within limits, then each candidate's own branch: see the decisions below).
   The candidates that reach the object now get a second batched IK of the N samples of each
   Ω(p_i) (i = 1..k; they serve as Eq. (5)'s targets of step i−1 and, when M = N, as Eq. (7)'s sources of
   step i) and one batched FK+Jacobian call; the others have Φ = 0 (φ = 0 at step 0, Eq. (7)) and
   t'_imp = 0, so their samples are not solved. The candidates that reached the object last cycle have their
   samples solved in the first call already (one OPW call per cycle in the steady state); a candidate that
   became reachable gets them in a second call, one that no longer is wastes its rows: the same numbers.
3. §B Eqs. (1)–(2): RJ from the joints along the means, limits tightened by the learnt joint deviations d'.
4. §C Eqs. (3)–(8): one decomposition of every sampled Jacobian (reused across steps when M = N), then every
   step at once (robots.indices.dexterity_index.dexterity_index_stacked), normalised by the arm's ψ_ref.
   The sample poses and the source → target directions are computed once per cycle for all robots.
5. §D Eqs. (9)–(10): link distances now and at p_1 (scene, camera line of sight, the other arms), impact
   times, t_transf estimated from the approach motion, availability, CR.
6. §E Eq. (11) Reval per candidate; each robot keeps its best grasp (highest Reval among those it can take
   over in time).
7. §F Eqs. (12)–(13): Q with the acceleration-dependent A/B and the hysteresis k; Rsel.

Steps 2–5 run for all robots at once (issue #3, the cycle's cost is mostly a fixed cost per numpy call): the
robots of one arm model share each call, each pose solved in its own arm's base frame
(:func:`robots.kinematics.arm_model.ik_arms`: one OPW call for every robot's stage-A poses, one for every
stage-B pose), one eigen/SVD pass and one Eqs. (5)–(8) pass over every robot's candidates (ψ_ref per
candidate), one scene query and one gripper query over every robot's configurations (each robot's own
capsules masked out; the free robots' open-jaw approach rows in the same scene query, the other arms masked
out of them), one forward pass per robot for its Jacobians, distances, pre-grasps and measured joints. The
numbers are those of one robot at a time (tests/robots/selection).

Decisions of this module (beyond EQUATIONS.md):

- Distances exclude the arm's ``base_link`` capsule (it cannot move: its contact with the table it is
  mounted on is structural); the other arms' capsules, base included, are obstacles.
- Eq. (10)'s denominator is T_max by default, or the paper's best t'_imp among the candidates that could take
  the task on every other test (``method.collision.cr_scale``, robots.indices.impact_time_scale says why).
- Gripper–gripper distances (two grippers on the shared cube) use ``handover_safety_distance``; every other
  distance ``safety_distance``. A holding arm's fingers are not measured against the line of sight (they
  touch the object the camera looks at; the line of sight stops short of it).
- Every pose of a candidate (the k means, the pre-grasp, the samples of Ω) is solved on ONE IK branch: the
  branch of the robot's measured joints when it is on the object, else the branch its approach to that grasp
  ends on (robots.kinematics.ik_branch). A pose that branch does not reach within limits is unreachable
  (J_eval = 0, ψ = 0), never solved on a branch the arm could only reach by a flip.
- The joint deviations d' are learnt from the active robot (its IK along the predicted means vs. the joints
  it then measured) and shared by all robots of the same model.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.collision.collision_scene import CollisionScene
from robots.collision.obstacle import validated_pose
from robots.geometry.se3 import pose_inverse
from robots.indices.collision_risk import (
    availability_of,
    collision_risk_of,
    link_impact_times,
    transfer_times,
)
from robots.indices.impact_time_scale import impact_time_scale
from robots.indices.joint_limit_index import weighted_joint_limit_index_batch
from robots.indices.manipulability import velocity_ellipsoid
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import grasp_faces, object_grasps
from robots.kinematics.kinematics_errors import InvalidJointInputError
from robots.prediction.prediction_deviation import JointPredictionDeviation
from robots.prediction.trajectory_predictor import TrajectoryPredictor
from robots.selection.candidate_dexterity import candidate_dexterity
from robots.selection.candidate_distances import (
    CandidateDistanceQuery,
    distance_configurations,
    open_approach_needed,
)
from robots.selection.candidate_ik import CandidateIkSolver
from robots.selection.candidate_indices import CandidateIndices
from robots.selection.chain_lookahead import ChainPlan, HandoverOption
from robots.selection.cycle_samples import CycleSamples, cycle_means, sample_cycle
from robots.selection.decision_function import (
    HysteresisTuner,
    RevalHistory,
    SelectionCandidate,
    accel_weights,
    select_robot,
)
from robots.selection.lookahead_plans import LookaheadPlans, planned_grasps
from robots.selection.psi_reference import psi_reference
from robots.selection.selection_result import (
    EvaluationInput,
    ManipulabilityEllipsoid,
    RobotEvaluation,
    RobotInput,
    SelectionResult,
)
from robots.selection.time_to_trouble import TroubleForecast

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]

logger = logging.getLogger(__name__)


def singularity_guard_mode(cell: CellConfig, override: str | None = None) -> str:
    """``"core"`` (default: the guard looks at the samples in the 68 % region of Ω, see
    robots.indices.dexterity_index) or ``"every_sample"`` (the paper's literal reading): ``override``, else
    ``method.dexterity.singularity_guard``."""
    mode = override if override is not None else cell.method.dexterity.singularity_guard
    if mode not in ("core", "every_sample"):
        raise ValueError(f"method.dexterity.singularity_guard must be 'core' or 'every_sample', got {mode!r}")
    return mode


class Evaluator:
    """Evaluates every robot of a cell each selection cycle (see the module docstring)."""

    def __init__(
        self,
        cell: CellConfig,
        arms: dict[str, ArmModel],
        scene: CollisionScene,
        *,
        singularity_guard: str | None = None,
    ) -> None:
        """``singularity_guard``: ``"core"`` or ``"every_sample"`` (see :func:`singularity_guard_mode`);
        None takes the cell's."""
        self._cell = cell
        self._arms = arms
        self._scene = scene
        m = cell.method
        self._T_s = m.timing.selection_period_s
        self._k = m.prediction.horizon_steps
        self._N = m.dexterity.samples_next
        self._M = m.dexterity.samples_current
        self._guard_mode = singularity_guard_mode(cell, singularity_guard)
        self.T_object_tool = object_grasps(cell.object)
        """(n, 4, 4) the grasps (``object_grasps``: every face at 0°, some also at further jaw angles)."""
        self._grasp_faces = grasp_faces(cell.object)
        self.T_tool_object = pose_inverse(self.T_object_tool)
        self.predictor = TrajectoryPredictor(m.prediction, selection_period_s=self._T_s)
        self.joint_deviation = JointPredictionDeviation(m.prediction, step_s=self._T_s)
        self._history = {rid: RevalHistory(max_len=max(50, 2 * m.selection.slope_cycles)) for rid in arms}
        self._tuner = HysteresisTuner(m.selection) if m.selection.auto_hysteresis else None
        self._lookahead = LookaheadPlans(cell, arms, self.T_tool_object)
        """The look-ahead's state between cycles (robots.selection.lookahead_plans)."""
        self._last_selected: str | None = None
        self._ik = CandidateIkSolver(arms, self.T_object_tool, pregrasp_standoff_m=cell.object.pregrasp_standoff)
        """Step 2, the candidates' IK (robots.selection.candidate_ik)."""
        self._psi_ref = {rid: psi_reference(arm, self.T_tool_object[0], m.dexterity) for rid, arm in arms.items()}
        self._distance_query = CandidateDistanceQuery(arms, scene, m.collision, object_size_m=cell.object.size)
        """§D's link distances (robots.selection.candidate_distances)."""

    # ------------------------------------------------------------------------------------------------------

    @property
    def cell(self) -> CellConfig:
        """The cell this evaluator scores."""
        return self._cell

    @property
    def arms(self) -> dict[str, ArmModel]:
        """The arm models by robot id."""
        return self._arms

    @property
    def scene(self) -> CollisionScene:
        """The collision scene (static obstacles, camera line of sight)."""
        return self._scene

    @property
    def singularity_guard(self) -> str:
        """``"core"`` or ``"every_sample"``: which samples the singularity guard looks at."""
        return self._guard_mode

    @property
    def reval_histories(self) -> dict[str, RevalHistory]:
        """Each robot's recent (time, Reval), feeding dReval/dt of Eq. (12) (read-only use)."""
        return self._history

    def hysteresis_k(self, time_s: float) -> float:
        """The hysteresis k of Eq. (12) at ``time_s`` [s] (the tuner's when ``auto_hysteresis``)."""
        return self._tuner.k(time_s) if self._tuner is not None else self._cell.method.selection.hysteresis_k

    def candidate_grasps(self, r: RobotInput, inp: EvaluationInput) -> tuple[int, ...]:
        """§V: the robot executing the task on its current grasp, every other robot on every free grasp."""
        return self._candidate_grasps(r, inp)

    def psi_ref(self, robot_id: str) -> float:
        """ψ_ref of an arm [m/s per rad/s] (§C): the configured percentile of σ_max of J_s over its workspace."""
        return self._psi_ref[robot_id]

    # ------------------------------------------------------------------------------------------------------

    def evaluate(self, inp: EvaluationInput) -> SelectionResult:
        """One selection cycle (§III–IV)."""
        t0 = time.perf_counter()
        m = self._cell.method
        self._check_input(inp)  # before any learnt state (predictor, deviations, histories) is updated
        pred = self.predictor.predict(inp.trajectory)
        T_now = np.asarray(inp.T_world_object, dtype=np.float64)
        means = cycle_means(pred, T_now)
        T_means = means.T_world_means  # (k+1, 4, 4)
        samples = sample_cycle(
            means,
            m.dexterity,
            samples_next=self._N,
            samples_current=self._M,
            guard_core_only=self._guard_mode == "core",
        )

        robots = {r.robot_id: r for r in inp.robots}
        active = robots.get(inp.active_id) if inp.active_id is not None else None
        todo: list[tuple[RobotInput, tuple[int, ...]]] = []
        for r in inp.robots:
            if r.faulted:
                continue
            grasps = self._candidate_grasps(r, inp)
            if not grasps:
                continue
            todo.append((r, grasps))
        candidates = self._evaluate_robots(todo, robots, T_means, samples, active) if todo else {}
        forecasts = self._lookahead.forecasts(inp, candidates, T_means, pred.times_s)
        plan = self._lookahead.plan_for(inp)
        plan_grasp = planned_grasps(plan)

        # Eq. (10) across robots, Eq. (9) against the active robot's impact time
        T_max = m.collision.t_max_s
        t_imp_active = (
            float(candidates[active.robot_id].t_imp[0])
            if active is not None and active.robot_id in candidates
            else T_max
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
            ((c.t_imp, self._eligible(c, rid == inp.active_id, t_imp_active)) for rid, c in candidates.items()),
            mode=m.collision.cr_scale,
            t_max_s=T_max,
        )
        A, _B = accel_weights(pred.acceleration, m.selection)
        evaluations: dict[str, RobotEvaluation] = {}
        sel_candidates: list[SelectionCandidate] = []
        for r in inp.robots:
            ev = self._robot_evaluation(
                r,
                candidates.get(r.robot_id),
                inp,
                t_imp_top,
                t_imp_active,
                T_now,
                forecasts.get(r.robot_id),
                plan_grasp.get(r.robot_id),
            )
            self._history[r.robot_id].append(inp.time_s, ev.Reval)
            slope = self._history[r.robot_id].slope(cycles=m.selection.slope_cycles)
            evaluations[r.robot_id] = ev
            sel_candidates.append(
                SelectionCandidate(
                    r.robot_id,
                    ev.Reval,
                    slope,
                    available=ev.available,
                    reason=ev.reason,
                    availability=ev.availability,
                    time_to_trouble_s=ev.time_to_trouble_s,
                    t_transf_s=ev.t_transf_s,
                )
            )
        k_hyst = self._tuner.k(inp.time_s) if self._tuner is not None else m.selection.hysteresis_k
        selection = select_robot(
            sel_candidates,
            active_id=inp.active_id,
            A=A,
            hysteresis_k=k_hyst,
            urgency_availability=m.selection.urgency_availability if threatened else None,
            lookahead_margin_s=m.selection.lookahead_margin_s if forecasts and plan is None else None,
        )
        selection = self._lookahead.decide(
            selection,
            plan,
            inp=inp,
            sel_candidates=sel_candidates,
            evaluations=evaluations,
            T_means=T_means,
            times_s=pred.times_s,
        )
        if self._tuner is not None and selection.selected not in (None, self._last_selected):
            self._tuner.note_transfer(inp.time_s)
        if selection.selected is not None:
            self._last_selected = selection.selected
        for c in sel_candidates:
            ev = evaluations[c.robot_id]
            evaluations[c.robot_id] = dataclasses.replace(ev, dReval_dt=c.dreval_dt, Q=selection.Q[c.robot_id])

        # the chain look-ahead for the next cycle, computed by refresh_plan() once this result is sent
        self._lookahead.end_cycle(inp, candidates, T_means, pred.times_s)

        # learn d' from the active robot: its IK along the predicted means vs. the joints it will measure
        if active is not None and active.robot_id in candidates:
            self.joint_deviation.observe(np.array([inp.time_s]), active.q[None])
            self.joint_deviation.record(inp.time_s, candidates[active.robot_id].theta_means[0])

        return SelectionResult(
            time_s=inp.time_s,
            selected=selection.selected,
            hold_reason=selection.hold_reason,
            prediction=means.prediction,
            robots=evaluations,
            A=A,
            compute_time_s=time.perf_counter() - t0,
            operator_speed_scale=self._lookahead.speed_scale,
            urgent=selection.urgent,
        )

    @property
    def last_plan(self) -> ChainPlan | None:
        """The chain look-ahead's plan the last cycle followed (None: none applied)."""
        return self._lookahead.last_plan

    def refresh_plan(self) -> ChainPlan | None:
        """Make the chain look-ahead's plan (:mod:`robots.selection.chain_lookahead`) from the cycle just
        evaluated, for the next cycle's :meth:`evaluate` (None: no plan applies).

        It takes tens of milliseconds: the selection worker calls it once the cycle's result is sent, so the
        plan never delays an answer; the next cycle, one T_s later, follows it (its handover windows are
        ``lookahead_step_s`` wide). A caller that never calls it gets the evaluation without the chain
        look-ahead (the time-to-trouble rule)."""
        return self._lookahead.refresh()

    def keep_plan(self) -> None:
        """No new plan this cycle: the next one follows the last plan if it is still for its situation and at
        most 2.5 periods old, else none."""
        self._lookahead.keep()

    def drop_plan(self) -> None:
        """No plan for the next cycle (the caller had no time to make it): that cycle decides without one."""
        self._lookahead.drop()

    def _check_input(self, inp: EvaluationInput) -> None:
        """Bad input raises before anything is learnt from it: every robot known, its measured joints (6,)
        finite [rad], the object pose a rigid transform (the trajectory is the predictor's own check, which
        also comes before its update). :class:`InvalidJointInputError`, :class:`InvalidPoseError`."""
        for r in inp.robots:
            if r.robot_id not in self._arms:
                raise InvalidJointInputError(f"unknown robot {r.robot_id!r} (the cell has {sorted(self._arms)})")
            q = np.asarray(r.q)
            if q.shape != (6,) or not np.all(np.isfinite(q)):
                raise InvalidJointInputError(f"{r.robot_id}: measured joints must be 6 finite values, got {q!r}")
        validated_pose(inp.T_world_object, what="T_world_object")

    # ------------------------------------------------------------------------------------------------------

    def _candidate_grasps(self, r: RobotInput, inp: EvaluationInput) -> tuple[int, ...]:
        """§V: the robot executing the task on its current grasp, every other robot on every free grasp."""
        if r.robot_id == inp.active_id and r.grasp is not None:
            return (r.grasp,)
        if r.grasp is not None:  # the incoming robot of a transfer (approaching or holding) keeps its grasp
            return (r.grasp,)
        # a face another arm holds is busy at every jaw angle (two grippers never share a face)
        busy_faces = {self._grasp_faces[g] for g in inp.busy_grasps}
        return tuple(g for g, f in enumerate(self._grasp_faces) if f not in busy_faces)

    def _evaluate_robots(
        self,
        todo: list[tuple[RobotInput, tuple[int, ...]]],
        robots: dict[str, RobotInput],
        T_means: Array,
        samples: CycleSamples,
        active: RobotInput | None,
    ) -> dict[str, CandidateIndices]:
        """Steps 2–5 for every robot that has candidates: ``todo`` (robot, its C grasps).

        For speed the robots share each batched call (same RX60 model: one OPW IK of every robot's stage-A
        poses, one of every stage-B pose, one decomposition of every sampled Jacobian, one Eqs. (5)–(8)
        pass); the numbers are those of one robot at a time.
        """
        m = self._cell.method
        arms = [self._arms[r.robot_id] for r, _ in todo]
        cands = self._ik.solve(todo, self.T_tool_object, T_means, samples, active)
        d_prime = self.joint_deviation.std()
        stage: list[tuple[Array, BoolArray, Array, Array, Array, Array, IntArray]] = []
        thetas = [c.theta_means for c in cands]
        # §B, Eqs. (1)–(2), one call for the robots of the same joint limits
        jl: list[tuple[Array, Array] | None] = [None] * len(todo)
        for members in _groups(len(arms), lambda i, j: _same_limits(arms[i], arms[j])):
            J_bar_g, RJ_g = weighted_joint_limit_index_batch(
                np.concatenate([thetas[i] for i in members]),
                arms[members[0]].q_lower,
                arms[members[0]].q_upper,
                d_prime,
                b=m.joint_limits.b,
            )
            start = 0
            for i in members:
                n_i = thetas[i].shape[0]
                jl[i] = (J_bar_g[start : start + n_i], RJ_g[start : start + n_i])
                start += n_i
        for ci, jl_i in zip(cands, jl, strict=True):
            assert jl_i is not None
            stage.append((ci.q, ci.reachable, ci.q_safe, ci.theta_means, jl_i[0], jl_i[1], ci.live))

        # the configurations of §D and the robot where it is now (an obstacle of the others) join the forward
        # pass of its Jacobians
        configs = [distance_configurations(ci, active) for ci in cands]
        Qn = {ci.robot.robot_id: q for ci, (q, _) in zip(cands, configs, strict=True) if q is not None}
        extra = [e for _, e in configs]

        # §C, Eqs. (3)–(8), only for the candidates that reach the object now (Φ = 0 for the others: an
        # unreachable current pose has φ = 0 at step 0). Stage B: their k·N targets [and (k−1)·M sources].
        dex = candidate_dexterity(cands, self._arms, extra, samples, self._psi_ref, m.dexterity)
        Phis, singulars, J_nows = [x.Phi for x in dex], [x.singular for x in dex], [x.J_now for x in dex]
        extra_frames = [x.extra_frames for x in dex]

        # §D, Eqs. (9)–(10); the free robots' open-jaw approach check in the same scene query
        frames_of = {r.robot_id: f for (r, _), f in zip(todo, extra_frames, strict=True)}
        open_ids = {r.robot_id for r, _ in todo if r.robot_id in Qn and open_approach_needed(r, active)}
        distances = self._distance_query.measure(Qn, robots, T_means, frames_of, open_ids) if Qn else {}
        out: dict[str, CandidateIndices] = {}
        c = m.collision
        for (r, grasps), arm, (Q, ok, Q_safe, theta, J_bar, RJ, live), Phi, singular, J_now in zip(
            todo, arms, stage, Phis, singulars, J_nows, strict=True
        ):
            C = len(grasps)
            q_act = Q_safe[:, 0]
            t_imp = np.zeros(C)
            dmin = np.full(C, np.inf)
            nearest: list[str | None] = [None] * C
            if live.size:
                dist = distances[r.robot_id]
                t_imp[live] = link_impact_times(
                    dist.clearance_now, dist.clearance_next, T_s=self._T_s, T_max=c.t_max_s
                ).min(axis=1)
                dmin[live] = dist.min_distance_now_m
                for j, name in zip(live.tolist(), dist.nearest_now, strict=True):
                    nearest[j] = name
            if r is active:
                t_transf = np.zeros(C)
            else:
                both = ok[:, -1] & ok[:, 0]
                d_open = distances[r.robot_id].open_clearance_m if r.robot_id in distances else None
                if d_open is not None:
                    # a free robot must get there with its jaws OPEN: its pre-grasp and its grasp pose before
                    # closing, fingers included against the line of sight, outside every static margin
                    both[live] &= self._open_approach_clear(d_open)
                t_transf = transfer_times(
                    r.q, Q_safe[:, -1], q_act, arm.v_max, collision=c, gripper=self._cell.gripper
                )
                t_transf = np.where(both, t_transf, np.inf)
            out[r.robot_id] = CandidateIndices(
                grasps=grasps,
                q_now=np.where(ok[:, 0, None], Q[:, 0], np.nan),
                reachable_now=ok[:, 0].copy(),
                J_bar=J_bar,
                RJ=RJ,
                Phi=Phi,
                singular=singular,
                t_imp=t_imp,
                t_transf=t_transf,
                min_distance=dmin,
                nearest=tuple(nearest),
                J_now=J_now,
                theta_means=theta,
            )
        return out

    def _open_approach_clear(self, d_open: Array) -> BoolArray:
        """(L,) whether the approach of L candidates can be made with open jaws, from ``d_open`` (2L,) [m]:
        the smallest distance of any moving capsule, gripper open, to the static obstacles and the camera's
        line of sight (fingers included) at the pre-grasp configurations (L), then at the grasp
        configurations (L) (robots.selection.candidate_distances).

        Both must be at least the safety distance: the guard refuses the approach legs otherwise (an open
        finger entering the line of sight next to the cube), so such a grasp cannot be taken over:
        t_transf = ∞ (Eq. 9).
        """
        L = d_open.shape[0] // 2
        margin = self._cell.method.collision.safety_distance
        return np.asarray((d_open[:L] >= margin) & (d_open[L:] >= margin), dtype=bool)

    @staticmethod
    def _eligible(cand: CandidateIndices, is_active: bool, t_imp_active: float) -> BoolArray:
        """(C,) the candidates that pass every test of the selection but CR: reachable now, RJ > 0, Φ > 0 and
        able to take over in time (Av ≥ 0, Eq. (9))."""
        Av = np.array(availability_of(cand.t_transf.tolist(), t_imp_active, is_active=is_active))
        return np.asarray(cand.reachable_now & (cand.RJ > 0.0) & (cand.Phi > 0.0) & (Av >= 0.0), dtype=bool)

    def _robot_evaluation(
        self,
        r: RobotInput,
        cand: CandidateIndices | None,
        inp: EvaluationInput,
        t_imp_top: float,
        t_imp_active: float,
        T_now: Array,
        forecast: list[TroubleForecast] | None = None,
        planned: HandoverOption | None = None,
    ) -> RobotEvaluation:
        if cand is None:
            why = f"faulted: {r.fault_reason or 'backend fault'}" if r.faulted else "no free grasp"
            return _unavailable(r.robot_id, why)
        is_active = r.robot_id == inp.active_id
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
            step = self._cell.method.selection.lookahead_step_s
            horizon = self._cell.method.selection.lookahead_horizon_s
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
            ellipsoid = ManipulabilityEllipsoid(center=T_now[:3, 3].copy(), axes=axes, radii=radii)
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


def _groups(n: int, same: Callable[[int, int], bool]) -> list[list[int]]:
    """Indices 0..n−1 grouped (in order) by ``same(i, first of the group)``."""
    groups: list[list[int]] = []
    for i in range(n):
        for g in groups:
            if same(i, g[0]):
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


def _same_limits(a: ArmModel, b: ArmModel) -> bool:
    return a is b or a.ik_key[1:] == b.ik_key[1:]  # the joint limits' bytes (ArmModel.ik_key)


def _unavailable(robot_id: str, reason: str) -> RobotEvaluation:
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
