"""The per-cycle entry point of §III–IV: every robot on every free grasp, the indices, Q and Rsel.

One :class:`Evaluator` per service. Every selection period T_s the service calls :meth:`Evaluator.evaluate`
with the arms' measured joints, who holds the object with which grasp, and the operator's recent object
trajectory; it returns a :class:`~robots.selection.selection_result.SelectionResult`.

Per cycle (EQUATIONS.md §A–F):

1. §A: predict the operator's trajectory k steps ahead, each point a distribution Ω(p_i, d_i). Point 0 is
   where the object is now (the holding arm's pose, d_0 = 0); points 1..k are the prediction.
2. For each robot, its candidate grasps: the active robot its current grasp, every other robot every free
   grasp. One batched IK per robot solves, for every candidate, the object now, the k predicted means, the N
   samples of each Ω(p_i) (i = 1..k; they serve as Eq. (5)'s targets of step i−1 and, when M = N, as Eq. (7)'s
   sources of step i) and the pre-grasp; one batched FK+Jacobian call follows.
3. §B Eqs. (1)–(2): RJ from the joints along the means, limits tightened by the learnt joint deviations d'.
4. §C Eqs. (3)–(8): Φ from the sampled Jacobians (robots.indices.dexterity_index), normalised by the arm's ψ_ref.
5. §D Eqs. (9)–(10): link distances now and at p_1 (scene, camera line of sight, the other arms), impact
   times, t_transf estimated from the approach motion, availability, CR.
6. §E Eq. (11) Reval per candidate; each robot keeps its best grasp (highest Reval among those it can take
   over in time).
7. §F Eqs. (12)–(13): Q with the acceleration-dependent A/B and the hysteresis k; Rsel.

Decisions of this module (beyond EQUATIONS.md):

- Distances exclude the arm's ``base_link`` capsule (it cannot move: its contact with the table it is
  mounted on is structural); the other arms' capsules, base included, are obstacles.
- Gripper–gripper distances (two grippers on the shared cube) use ``handover_safety_distance``; every other
  distance ``safety_distance``. A holding arm's fingers are not measured against the line of sight (they
  touch the object the camera looks at; the line of sight stops short of it).
- The joint deviations d' are learnt from the active robot (its IK along the predicted means vs. the joints
  it then measured) and shared by all robots of the same model.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.collision.collision_scene import CollisionScene
from robots.collision.segment_distance import capsule_distances
from robots.geometry.se3 import matrix_to_quat, pose_inverse, pose_matrix
from robots.indices.collision_risk import (
    availability,
    collision_risk,
    link_impact_times,
    transfer_time,
)
from robots.indices.dexterity_index import (
    DexterityStep,
    dexterity_index,
    guard_sigma_min,
    psi_reference_from_jacobians,
)
from robots.indices.distribution_sampling import DistributionSamples, sample_distribution
from robots.indices.joint_limit_index import weighted_joint_limit_index_batch
from robots.indices.manipulability import velocity_ellipsoid
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import N_GRASPS, object_grasps, pregrasp_pose
from robots.prediction.prediction_deviation import JointPredictionDeviation
from robots.prediction.trajectory_predictor import TrajectoryPredictor
from robots.selection.decision_function import (
    HysteresisTuner,
    RevalHistory,
    SelectionCandidate,
    accel_weights,
    select_robot,
)
from robots.selection.selection_result import (
    EvaluationInput,
    ManipulabilityEllipsoid,
    PredictedTrajectory,
    RobotEvaluation,
    RobotInput,
    SelectionResult,
)

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

logger = logging.getLogger(__name__)

URGENCY_AVAILABILITY = 0.3
"""Default Av threshold of the urgency rule (robots.selection.decision_function) until the cell schema has
``SelectionConfig.urgency_availability``."""

_PSI_REF_SAMPLES = 4000
"""Random configurations used for ψ_ref (fixed seed: a property of the arm model, not of the run)."""


@dataclass(frozen=True)
class _CandidateIndices:
    """One robot's candidates (C grasps) after steps 2–5, before the choice of its best grasp."""

    grasps: tuple[int, ...]
    q_now: Array  # (C, 6) NaN where unreachable
    reachable_now: BoolArray  # (C,)
    J_bar: Array  # (C, 6)
    RJ: Array  # (C,)
    Phi: Array  # (C,)
    singular: BoolArray  # (C,)
    t_imp: Array  # (C,)
    t_transf: Array  # (C,)
    min_distance: Array  # (C,) [m] now, before the margins
    nearest: tuple[str, ...]  # (C,)
    J_now: Array  # (C, 6, 6)
    theta_means: Array  # (C, k+1, 6)


class Evaluator:
    """Evaluates every robot of a cell each selection cycle (see the module docstring)."""

    def __init__(self, cell: CellConfig, arms: dict[str, ArmModel], scene: CollisionScene) -> None:
        self._cell = cell
        self._arms = arms
        self._scene = scene
        m = cell.method
        self._T_s = m.timing.selection_period_s
        self._k = m.prediction.horizon_steps
        self._N = m.dexterity.samples_next
        self._M = m.dexterity.samples_current
        self.T_object_tool = object_grasps(cell.object)
        """(6, 4, 4) the grasps."""
        self.T_tool_object = pose_inverse(self.T_object_tool)
        self.predictor = TrajectoryPredictor(m.prediction, selection_period_s=self._T_s)
        self.joint_deviation = JointPredictionDeviation(m.prediction, step_s=self._T_s)
        self._history = {rid: RevalHistory(max_len=max(50, 2 * m.selection.slope_cycles)) for rid in arms}
        self._tuner = HysteresisTuner(m.selection) if m.selection.auto_hysteresis else None
        self._last_selected: str | None = None
        self._psi_ref = {rid: self._psi_reference(arm) for rid, arm in arms.items()}
        self._moving_caps = {
            rid: np.array([i for i, c in enumerate(arm.capsules) if c.name != "base_link"], dtype=np.int64)
            for rid, arm in arms.items()
        }
        self._gripper_caps = {
            rid: np.array([i for i, c in enumerate(arm.capsules) if c.name.startswith("gripper")], dtype=np.int64)
            for rid, arm in arms.items()
        }
        self._finger_caps = {
            rid: [
                int(np.flatnonzero(self._moving_caps[rid] == i)[0])
                for i, c in enumerate(arm.capsules)
                if c.name.startswith("gripper_finger")
            ]
            for rid, arm in arms.items()
        }

    # ------------------------------------------------------------------------------------------------------

    def psi_ref(self, robot_id: str) -> float:
        """ψ_ref of an arm [m/s per rad/s] (§C): the configured percentile of σ_max of J_s over its workspace."""
        return self._psi_ref[robot_id]

    def _psi_reference(self, arm: ArmModel) -> float:
        d = self._cell.method.dexterity
        rng = np.random.default_rng(20090601)
        Q = rng.uniform(arm.q_lower, arm.q_upper, size=(_PSI_REF_SAMPLES, 6))
        J = arm.object_jacobians(Q, self.T_tool_object[0])
        return psi_reference_from_jacobians(
            J, d.characteristic_length, d.psi_ref_percentile, translation_only=d.translation_only
        )

    # ------------------------------------------------------------------------------------------------------

    def evaluate(self, inp: EvaluationInput) -> SelectionResult:
        """One selection cycle (§III–IV)."""
        t0 = time.perf_counter()
        m = self._cell.method
        pred = self.predictor.predict(inp.trajectory)
        std = pred.std.copy()
        std[0] = 0.0  # point 0 is the object where it is now
        positions = pred.positions.copy()
        quats = pred.orientations_wxyz.copy()
        T_now = np.asarray(inp.T_world_object, dtype=np.float64)
        positions[0] = T_now[:3, 3]
        quats[0] = matrix_to_quat(T_now[:3, :3])
        T_means = pose_matrix(positions, quats)  # (k+1, 4, 4)
        T_means[0] = T_now

        # N samples of each Ω(p_i), i = 1..k (shared by every robot: they are the object's poses)
        targets = sample_distribution(
            positions[1:], quats[1:], std[1:], self._N, coverage_sigmas=m.dexterity.coverage_sigmas
        )
        if self._M == self._N:
            sources = targets
        else:
            sources = sample_distribution(
                positions[1:], quats[1:], std[1:], self._M, coverage_sigmas=m.dexterity.coverage_sigmas
            )

        robots = {r.robot_id: r for r in inp.robots}
        active = robots.get(inp.active_id) if inp.active_id is not None else None
        candidates: dict[str, _CandidateIndices] = {}
        for r in inp.robots:
            if r.faulted:
                continue
            grasps = self._candidate_grasps(r, inp)
            if not grasps:
                continue
            candidates[r.robot_id] = self._evaluate_robot(
                r, grasps, robots, inp, T_means, targets, sources, std, is_active=r is active
            )

        # Eq. (10) across robots, Eq. (9) against the active robot's impact time
        T_max = m.collision.t_max_s
        all_t_imp = [c.t_imp for c in candidates.values()]
        t_imp_top = float(max((float(np.max(t)) for t in all_t_imp if t.size), default=0.0))
        t_imp_active = (
            float(candidates[active.robot_id].t_imp[0])
            if active is not None and active.robot_id in candidates
            else T_max
        )
        if inp.object_held and t_imp_active > 0.0:
            # held still, the active arm does not approach anything: no impact within the horizon (Eq. 9)
            t_imp_active = T_max
        A, _B = accel_weights(pred.acceleration, m.selection)
        evaluations: dict[str, RobotEvaluation] = {}
        sel_candidates: list[SelectionCandidate] = []
        for r in inp.robots:
            ev = self._robot_evaluation(r, candidates.get(r.robot_id), inp, t_imp_top, t_imp_active, T_now)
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
                )
            )
        k_hyst = self._tuner.k(inp.time_s) if self._tuner is not None else m.selection.hysteresis_k
        selection = select_robot(
            sel_candidates,
            active_id=inp.active_id,
            A=A,
            hysteresis_k=k_hyst,
            urgency_availability=getattr(m.selection, "urgency_availability", URGENCY_AVAILABILITY),
        )
        if self._tuner is not None and selection.selected not in (None, self._last_selected):
            self._tuner.note_transfer(inp.time_s)
        if selection.selected is not None:
            self._last_selected = selection.selected
        for c in sel_candidates:
            ev = evaluations[c.robot_id]
            evaluations[c.robot_id] = dataclasses.replace(ev, dReval_dt=c.dreval_dt, Q=selection.Q[c.robot_id])

        # learn d' from the active robot: its IK along the predicted means vs. the joints it will measure
        if active is not None and active.robot_id in candidates:
            self.joint_deviation.observe(np.array([inp.time_s]), active.q[None])
            self.joint_deviation.record(inp.time_s, candidates[active.robot_id].theta_means[0])

        return SelectionResult(
            time_s=inp.time_s,
            selected=selection.selected,
            hold_reason=selection.hold_reason,
            prediction=PredictedTrajectory(
                times_s=pred.times_s,
                positions=positions,
                orientations_wxyz=quats,
                std=std,
                acceleration=pred.acceleration,
                window=pred.window,
            ),
            robots=evaluations,
            A=A,
            compute_time_s=time.perf_counter() - t0,
        )

    # ------------------------------------------------------------------------------------------------------

    def _candidate_grasps(self, r: RobotInput, inp: EvaluationInput) -> tuple[int, ...]:
        """§V: the robot executing the task on its current grasp, every other robot on every free grasp."""
        if r.robot_id == inp.active_id and r.grasp is not None:
            return (r.grasp,)
        if r.grasp is not None:  # the incoming robot of a transfer (approaching or holding) keeps its grasp
            return (r.grasp,)
        return tuple(g for g in range(N_GRASPS) if g not in inp.busy_grasps)

    def _evaluate_robot(
        self,
        r: RobotInput,
        grasps: tuple[int, ...],
        robots: dict[str, RobotInput],
        inp: EvaluationInput,
        T_means: Array,
        targets: DistributionSamples,
        sources: DistributionSamples,
        std: Array,
        *,
        is_active: bool,
    ) -> _CandidateIndices:
        m = self._cell.method
        arm = self._arms[r.robot_id]
        k, N = self._k, self._N
        C = len(grasps)
        T_to = self.T_tool_object[list(grasps)]  # (C, 4, 4)
        T_ot = self.T_object_tool[list(grasps)]
        tgt_T = pose_matrix(targets.positions, targets.quaternions)  # (k, N, 4, 4)
        reuse = sources is targets
        src_T = None if reuse else pose_matrix(sources.positions[:-1], sources.quaternions[:-1])
        T_pre = pregrasp_pose(T_means[0], T_ot, self._cell.object.pregrasp_standoff) @ T_to  # object at pre-grasp

        # the object poses to solve, per candidate: now, k means, k·N targets, [(k−1)·M sources], pre-grasp
        blocks = [
            np.broadcast_to(T_means, (C, k + 1, 4, 4)),
            np.broadcast_to(tgt_T.reshape(-1, 4, 4), (C, k * N, 4, 4)),
        ]
        if src_T is not None:
            blocks.append(np.broadcast_to(src_T.reshape(-1, 4, 4), (C, src_T.shape[0] * src_T.shape[1], 4, 4)))
        blocks.append(T_pre[:, None])
        T_all = np.concatenate(blocks, axis=1)  # (C, P, 4, 4)
        P = T_all.shape[1]
        T_to_all = np.broadcast_to(T_to[:, None], (C, P, 4, 4)).reshape(-1, 4, 4)
        ik = arm.ik(T_all.reshape(-1, 4, 4), T_to_all, r.q)
        Q = ik.q.reshape(C, P, 6)
        ok = ik.reachable.reshape(C, P)
        if is_active:  # the active robot is where it is: its measured joints, not an IK branch
            Q[:, 0] = r.q
            ok[:, 0] = True
        Q_safe = np.where(ok[..., None], Q, 0.0)
        J_all = np.asarray(arm.object_jacobians(Q_safe.reshape(-1, 6), T_to_all)).reshape(C, P, 6, 6)

        # §B, Eqs. (1)–(2)
        theta = np.where(ok[:, : k + 1, None], Q[:, : k + 1], np.nan)
        d_prime = self.joint_deviation.std()
        J_bar, RJ = weighted_joint_limit_index_batch(theta, arm.q_lower, arm.q_upper, d_prime, b=m.joint_limits.b)

        # §C, Eqs. (3)–(8)
        d = m.dexterity
        tgt_J = J_all[:, k + 1 : k + 1 + k * N].reshape(C, k, N, 6, 6)
        tgt_ok = ok[:, k + 1 : k + 1 + k * N].reshape(C, k, N)
        tgt_smin = guard_sigma_min(tgt_J, L=d.characteristic_length, translation_only=d.translation_only)
        if reuse:
            src_J, src_ok, src_pos, src_quat, src_dens = (
                tgt_J,
                tgt_ok,
                targets.positions,
                targets.quaternions,
                targets.densities,
            )
        else:
            off = k + 1 + k * N
            Mn = self._M
            src_J = J_all[:, off : off + (k - 1) * Mn].reshape(C, k - 1, Mn, 6, 6)
            src_ok = ok[:, off : off + (k - 1) * Mn].reshape(C, k - 1, Mn)
            src_pos, src_quat, src_dens = sources.positions, sources.quaternions, sources.densities
        steps = []
        for i in range(k):
            if i == 0:
                jac, val = J_all[:, 0:1], ok[:, 0:1]
                pos, quat, dens = T_means[0:1, :3, 3], _quat_of(T_means[0:1]), np.ones(1)
            else:
                jac, val = src_J[:, i - 1], src_ok[:, i - 1]
                pos, quat, dens = src_pos[i - 1], src_quat[i - 1], src_dens[i - 1]
            steps.append(
                DexterityStep(
                    jacobians=jac,
                    positions=pos,
                    quaternions=quat,
                    densities=dens,
                    valid=val,
                    next_positions=targets.positions[i],
                    next_quaternions=targets.quaternions[i],
                    next_densities=targets.densities[i],
                    next_valid=tgt_ok[:, i],
                    next_sigma_min=np.where(tgt_ok[:, i], tgt_smin[:, i], 0.0),
                    next_std=std[i + 1],
                )
            )
        dex = dexterity_index(
            steps,
            L=d.characteristic_length,
            psi_ref=self._psi_ref[r.robot_id],
            sigma_threshold=d.sigma_threshold,
            translation_only=d.translation_only,
            weights=d.horizon_weights,
        )

        # §D, Eqs. (9)–(10): distances now and at p_1
        q_act = Q_safe[:, 0]
        q_next = np.where(ok[:, 1, None], Q_safe[:, 1], q_act)
        d_act, d_next, dmin, nearest = self._distances(
            r.robot_id, np.concatenate([q_act, q_next]), robots, np.stack([T_means[0]] * C + [T_means[1]] * C)
        )
        c = m.collision
        t_imp = link_impact_times(d_act, d_next, T_s=self._T_s, T_max=c.t_max_s).min(axis=1)
        t_imp = np.where(ok[:, 0], t_imp, 0.0)
        if is_active:
            t_transf = np.zeros(C)
        else:
            q_pre = Q_safe[:, -1]
            t_transf = np.array(
                [
                    transfer_time(r.q, q_pre[j], q_act[j], arm.v_max, collision=c, gripper=self._cell.gripper)
                    if ok[j, -1] and ok[j, 0]
                    else np.inf
                    for j in range(C)
                ]
            )
        return _CandidateIndices(
            grasps=grasps,
            q_now=np.where(ok[:, 0, None], Q[:, 0], np.nan),
            reachable_now=ok[:, 0].copy(),
            J_bar=J_bar,
            RJ=RJ,
            Phi=dex.Phi,
            singular=dex.singular,
            t_imp=t_imp,
            t_transf=t_transf,
            min_distance=dmin,
            nearest=nearest,
            J_now=J_all[:, 0],
            theta_means=theta,
        )

    def _distances(
        self, robot_id: str, Qn: Array, robots: dict[str, RobotInput], T_object: Array
    ) -> tuple[Array, Array, Array, tuple[str, ...]]:
        """Link distances minus the margins for 2C configurations (C now, then C at p_1).

        Returns ``(d_act (C, c), d_next (C, c), min distance now (C,) [m], nearest obstacle now (C,))``.
        """
        m = self._cell.method.collision
        arm = self._arms[robot_id]
        moving = self._moving_caps[robot_id]
        S = arm.capsule_segments(Qn, jaw_width=self._cell.object.size)[:, moving]
        radii = arm.capsule_radii[moving]
        others: dict[str, tuple[Array, Array]] = {}
        grippers: list[tuple[Array, Array]] = []
        for oid, o in robots.items():
            if oid == robot_id:
                continue
            oarm = self._arms[oid]
            jaw = self._cell.object.size if o.holding else None
            seg = oarm.capsule_segments(o.q[None], jaw_width=jaw)[0]
            g = self._gripper_caps[oid]
            body = np.setdiff1d(np.arange(seg.shape[0]), g)
            others[oid] = (seg[body], oarm.capsule_radii[body])
            grippers.append((seg[g], oarm.capsule_radii[g]))
        ld = self._scene.link_distances(
            S,
            radii,
            T_world_object=T_object,
            others=others,
            exclude_links_from_los=self._finger_caps[robot_id],
        )
        dist = ld.distance - m.safety_distance
        if grippers:
            gs = np.concatenate([g[0] for g in grippers])  # (m, 2, 3)
            gr = np.concatenate([g[1] for g in grippers])
            cd = capsule_distances(S[:, :, None], radii[None, :, None], gs[None, None], gr[None, None, :])
            dist = np.minimum(dist, cd.distance.min(axis=2) - m.handover_safety_distance)
            raw_min = np.minimum(ld.distance, cd.distance.min(axis=2))
        else:
            raw_min = ld.distance
        C = Qn.shape[0] // 2
        names = ld.nearest
        j = np.argmin(raw_min[:C], axis=1)
        nearest = tuple(str(names[i, j[i]]) or "other arm's gripper" for i in range(C))
        return dist[:C], dist[C:], raw_min[:C].min(axis=1), nearest

    def _robot_evaluation(
        self,
        r: RobotInput,
        cand: _CandidateIndices | None,
        inp: EvaluationInput,
        t_imp_top: float,
        t_imp_active: float,
        T_now: Array,
    ) -> RobotEvaluation:
        if cand is None:
            why = f"faulted: {r.fault_reason or 'backend fault'}" if r.faulted else "no free grasp"
            return _unavailable(r.robot_id, why)
        is_active = r.robot_id == inp.active_id
        CR = collision_risk(np.append(cand.t_imp, t_imp_top))[:-1]
        # Eq. (9); a grasp whose approach cannot be solved has no finite t_transf: Av = −1 (JSON-safe)
        Av = availability(
            np.where(np.isfinite(cand.t_transf), cand.t_transf, 0.0),
            t_imp_active,
            is_active=np.full(len(cand.grasps), is_active),
        )
        Av = np.where(np.isfinite(cand.t_transf), np.maximum(Av, -1.0), -1.0)
        Reval = cand.RJ * cand.Phi * CR  # Eq. (11)
        # best grasp: highest Reval among those that can be taken over in time, then among all
        score = np.where(Av >= 0.0, Reval, -1.0 + Reval * 1e-3)
        j = int(np.argmax(score))
        reason: str | None = None
        if not cand.reachable_now[j]:
            reason = "unreachable"
        elif cand.RJ[j] <= 0.0:
            worst = int(np.argmin(cand.J_bar[j]))
            reason = f"joint limit J{worst + 1}"
        elif cand.Phi[j] <= 0.0:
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
            RJ=float(cand.RJ[j]),
            J_bar=cand.J_bar[j],
            Phi=float(cand.Phi[j]),
            CR=float(CR[j]),
            t_imp_s=float(cand.t_imp[j]),
            t_transf_s=float(cand.t_transf[j]) if np.isfinite(cand.t_transf[j]) else float("inf"),
            availability=float(Av[j]),
            Reval=float(Reval[j]) if reason is None or reason == "cannot take over in time" else 0.0,
            dReval_dt=0.0,
            Q=0.0,
            available=reason is None,
            reason=reason,
            ellipsoid=ellipsoid,
            min_distance_m=float(cand.min_distance[j]),
            nearest_obstacle=cand.nearest[j],
        )


def _quat_of(T: Array) -> Array:
    return matrix_to_quat(T[..., :3, :3])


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
