"""The per-cycle entry point of §III–IV: every robot on every free grasp, the indices, Q and Rsel.

One :class:`Evaluator` per service. Every selection period T_s the service calls :meth:`Evaluator.evaluate`
with the arms' measured joints, who holds the object with which grasp, and the operator's recent object
trajectory; it returns a :class:`~robots.selection.selection_result.SelectionResult`.

The evaluator orchestrates; each stage is a module of robots/selection with a typed result (EQUATIONS.md §A–F):

1. §A: predict the operator's trajectory k steps ahead, each point a distribution Ω(p_i, d_i); point 0 is the
   object where it is now (d_0 = 0). The N (and M) samples of each Ω and Eq. (4)'s directions, shared by every
   robot: ``cycle_samples`` (:class:`CycleMeans`, :class:`CycleSamples`).
2. Per robot its candidate grasps (:meth:`Evaluator.candidate_grasps`), and their IK on the branch the robot
   follows: the object now, the k means, the pre-grasp, and the samples of Ω of the candidates that reach the
   object now: ``candidate_ik`` (:class:`CandidateIk`).
3. §B Eqs. (1)–(2): RJ along the means, limits tightened by the learnt joint deviations d':
   ``candidate_joint_limits``.
4. §C Eqs. (3)–(8): Φ, normalised by the arm's ψ_ref (``psi_reference``): ``candidate_dexterity``.
5. §D Eqs. (9)–(10): link distances now and at p_1 (scene, camera line of sight, the other arms) and the
   open-jaw approach: ``candidate_distances``; t'_imp and t_transf: ``candidate_indices``
   (:class:`CandidateIndices`).
6. §E Eq. (11) Reval per candidate; each robot keeps its best grasp: ``grasp_choice``.
7. §F Eqs. (12)–(13): Q with the acceleration-dependent A/B and the hysteresis k; Rsel
   (``decision_function``), under the look-ahead (``lookahead_plans``: time to trouble, the chain plan).

Steps 2–5 run for all robots at once (issue #3, the cycle's cost is mostly a fixed cost per numpy call): the
robots of one arm model share each batched call; the numbers are those of one robot at a time
(tests/robots/selection). The joint deviations d' are learnt from the active robot (its IK along the
predicted means vs. the joints it then measured) and shared by all robots of the same model.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.collision.collision_scene import CollisionScene
from robots.collision.obstacle import validated_pose
from robots.geometry.se3 import pose_inverse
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
from robots.selection.candidate_ik import CandidateIkSolver, RobotGrasps
from robots.selection.candidate_indices import CandidateIndices, candidate_indices
from robots.selection.candidate_joint_limits import joint_limit_indices
from robots.selection.chain_lookahead import ChainPlan
from robots.selection.cycle_samples import CycleSamples, cycle_means, sample_cycle, singularity_guard_mode
from robots.selection.decision_function import (
    HysteresisTuner,
    RevalHistory,
    SelectionCandidate,
    accel_weights,
    select_robot,
)
from robots.selection.grasp_choice import impact_reference, robot_evaluation, selection_candidate
from robots.selection.lookahead_plans import LookaheadPlans, planned_grasps
from robots.selection.psi_reference import psi_reference
from robots.selection.selection_result import EvaluationInput, RobotEvaluation, RobotInput, SelectionResult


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
        """``singularity_guard``: ``"core"`` or ``"every_sample"`` (robots.selection.cycle_samples
        .singularity_guard_mode); None takes the cell's."""
        self._cell = cell
        self._arms = arms
        self._scene = scene
        m = cell.method
        self._T_s = m.timing.selection_period_s
        self._guard_mode = singularity_guard_mode(cell, singularity_guard)
        self.T_object_tool = object_grasps(cell.object)
        """(n, 4, 4) the grasps (``object_grasps``: every face at 0°, some also at further jaw angles)."""
        self._grasp_faces = grasp_faces(cell.object)
        self.T_tool_object = pose_inverse(self.T_object_tool)
        """(n, 4, 4) the object in the tool frame per grasp."""
        self.predictor = TrajectoryPredictor(m.prediction, selection_period_s=self._T_s)
        self.joint_deviation = JointPredictionDeviation(m.prediction, step_s=self._T_s)
        self._history = {rid: RevalHistory(max_len=max(50, 2 * m.selection.slope_cycles)) for rid in arms}
        self._tuner = HysteresisTuner(m.selection) if m.selection.auto_hysteresis else None
        self._last_selected: str | None = None
        self._psi_ref = {rid: psi_reference(arm, self.T_tool_object[0], m.dexterity) for rid, arm in arms.items()}
        self._ik = CandidateIkSolver(arms, self.T_object_tool, pregrasp_standoff_m=cell.object.pregrasp_standoff)
        """Step 2, the candidates' IK (robots.selection.candidate_ik)."""
        self._distance_query = CandidateDistanceQuery(arms, scene, m.collision, object_size_m=cell.object.size)
        """Step 5, §D's link distances (robots.selection.candidate_distances)."""
        self._lookahead = LookaheadPlans(cell, arms, self.T_tool_object)
        """The look-ahead's state between cycles (robots.selection.lookahead_plans)."""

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

    def psi_ref(self, robot_id: str) -> float:
        """ψ_ref of an arm [m/s per rad/s] (§C): the configured percentile of σ_max of J_s over its workspace."""
        return self._psi_ref[robot_id]

    def candidate_grasps(self, r: RobotInput, inp: EvaluationInput) -> tuple[int, ...]:
        """§V: the robot executing the task on its current grasp, every other robot on every free grasp."""
        if r.grasp is not None:  # the active robot, or the incoming robot of a transfer, keeps its grasp
            return (r.grasp,)
        # a face another arm holds is busy at every jaw angle (two grippers never share a face)
        busy_faces = {self._grasp_faces[g] for g in inp.busy_grasps}
        return tuple(g for g, f in enumerate(self._grasp_faces) if f not in busy_faces)

    # -- the chain look-ahead's plan, made by the selection worker between cycles --------------------------

    @property
    def last_plan(self) -> ChainPlan | None:
        """The chain look-ahead's plan the last cycle followed (None: none applied)."""
        return self._lookahead.last_plan

    def refresh_plan(self, should_stop: Callable[[], bool] | None = None) -> ChainPlan | None:
        """Make the chain look-ahead's plan (:mod:`robots.selection.chain_lookahead`) from the cycle just
        evaluated, for the next cycle's :meth:`evaluate` (None: no plan applies).

        It takes tens of milliseconds: the selection worker calls it once the cycle's result is sent, so the
        plan never delays an answer; the next cycle, one T_s later, follows it (its handover windows are
        ``lookahead_step_s`` wide). A caller that never calls it gets the evaluation without the chain
        look-ahead (the time-to-trouble rule).

        ``should_stop()`` (:meth:`ChainLookahead.plan`): True when the caller's time is up (the next request
        waits); the plan is then cut short and, as with :meth:`keep_plan`, the last one stays for the next
        cycle if it is still for its situation and fresh enough."""
        return self._lookahead.refresh(should_stop)

    def keep_plan(self) -> None:
        """No new plan this cycle: the next one follows the last plan if it is still for its situation and at
        most 2.5 periods old, else none."""
        self._lookahead.keep()

    def drop_plan(self) -> None:
        """No plan for the next cycle (the caller had no time to make it): that cycle decides without one."""
        self._lookahead.drop()

    # -- a cycle ------------------------------------------------------------------------------------------

    def evaluate(self, inp: EvaluationInput) -> SelectionResult:
        """One selection cycle (§III–IV, the module docstring's steps)."""
        t0 = time.perf_counter()
        m = self._cell.method
        self._check_input(inp)  # before any learnt state (predictor, deviations, histories) is updated
        T_now = np.asarray(inp.T_world_object, dtype=np.float64)
        means = cycle_means(self.predictor.predict(inp.trajectory), T_now)  # 1. §A
        pred, T_means = means.prediction, means.T_world_means
        samples = sample_cycle(means, m.dexterity, guard_core_only=self._guard_mode == "core")
        robots = {r.robot_id: r for r in inp.robots}
        active = robots.get(inp.active_id) if inp.active_id is not None else None
        todo = [(r, g) for r in inp.robots if not r.faulted and (g := self.candidate_grasps(r, inp))]
        candidates = self._candidates(todo, robots, T_means, samples, active) if todo else {}  # 2.–5.

        forecasts = self._lookahead.forecasts(inp, candidates, T_means, pred.times_s)
        plan = self._lookahead.plan_for(inp)
        plan_grasp = planned_grasps(plan)
        impact = impact_reference(candidates, inp, m.collision)  # Eqs. (9)–(10) across robots
        A, _B = accel_weights(pred.acceleration, m.selection)
        evaluations: dict[str, RobotEvaluation] = {}
        scored: list[SelectionCandidate] = []
        for r in inp.robots:  # 6. §E
            rid = r.robot_id
            look, planned = forecasts.get(rid), plan_grasp.get(rid)
            ev = robot_evaluation(r, candidates.get(rid), inp, impact, m.selection, look, planned)
            self._history[rid].append(inp.time_s, ev.Reval)
            slope = self._history[rid].slope(cycles=m.selection.slope_cycles)
            evaluations[rid] = ev
            scored.append(selection_candidate(ev, slope))
        selection = select_robot(  # 7. §F, Eqs. (12)–(13)
            scored,
            active_id=inp.active_id,
            A=A,
            hysteresis_k=self.hysteresis_k(inp.time_s),
            urgency_availability=m.selection.urgency_availability if impact.threatened else None,
            lookahead_margin_s=m.selection.lookahead_margin_s if forecasts and plan is None else None,
        )
        selection = self._lookahead.decide(selection, plan, inp, scored, evaluations, T_means, pred.times_s)
        if self._tuner is not None and selection.selected not in (None, self._last_selected):
            self._tuner.note_transfer(inp.time_s)
        if selection.selected is not None:
            self._last_selected = selection.selected
        for c in scored:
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
            prediction=pred,
            robots=evaluations,
            A=A,
            compute_time_s=time.perf_counter() - t0,
            operator_speed_scale=self._lookahead.speed_scale,
            urgent=selection.urgent,
        )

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

    def _candidates(
        self,
        todo: list[RobotGrasps],
        robots: dict[str, RobotInput],
        T_means: npt.NDArray[np.float64],
        samples: CycleSamples,
        active: RobotInput | None,
    ) -> dict[str, CandidateIndices]:
        """Steps 2–5 for every robot that has candidates: ``todo`` (robot, its C grasps); ``T_means``
        (k+1, 4, 4) the object's means, row 0 now."""
        m = self._cell.method
        cands = self._ik.solve(todo, self.T_tool_object, T_means, samples, active)  # 2.
        arms = [self._arms[c.robot.robot_id] for c in cands]
        limits = joint_limit_indices(cands, arms, self.joint_deviation.std(), b=m.joint_limits.b)  # 3. §B
        # §D's configurations and the robot where it is now (an obstacle of the others) join the forward pass
        # of §C's Jacobians
        configs = [distance_configurations(c, active) for c in cands]
        Qn = {c.robot.robot_id: q for c, (q, _) in zip(cands, configs, strict=True) if q is not None}
        dex = candidate_dexterity(cands, self._arms, [e for _, e in configs], samples, self._psi_ref, m.dexterity)
        frames_of = {c.robot.robot_id: d.extra_frames for c, d in zip(cands, dex, strict=True)}  # 4. §C
        open_ids = {rid for rid in Qn if open_approach_needed(robots[rid], active)}
        distances = self._distance_query.measure(Qn, robots, T_means, frames_of, open_ids) if Qn else {}  # 5.
        return {
            c.robot.robot_id: candidate_indices(
                c,
                jl,
                d,
                distances.get(c.robot.robot_id),
                arm,
                is_active=c.robot is active,
                collision=m.collision,
                gripper=self._cell.gripper,
                selection_period_s=self._T_s,
            )
            for c, jl, d, arm in zip(cands, limits, dex, arms, strict=True)
        }
