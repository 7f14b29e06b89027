"""The per-cycle evaluation of :class:`~robots.selection.evaluator.Evaluator`, one pose at a time in plain loops.

The same equations (EQUATIONS.md §A–F) written as directly as possible: one IK call, one Jacobian and one
link-distance query per pose and configuration, Eq. (1) per joint and point, the dexterity of Eqs. (5)–(8)
through :func:`.dexterity_index_reference.dexterity_index_reference` (ψ = 1/‖J⁺u‖ from a pseudo-inverse,
not the SVD path), impact times per link. It exists to prove that the batched evaluator computes the same
numbers (``tests/robots/selection/test_evaluator.py``) and to measure what the batching buys
(``benchmarks/bench_selection_cycle.py``). It never mutates the evaluator: call it *before*
``Evaluator.evaluate`` on the same input, which then sees the same predictor state. Moved here from
``robots/selection/`` (issue 14): nothing the service runs uses it.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.collision.segment_distance import capsule_distances
from robots.geometry.se3 import matrix_to_quat, pose_matrix
from robots.indices.dexterity_index import guard_core
from robots.indices.distribution_sampling import sample_distribution
from robots.kinematics.capsule_role import CapsuleRole
from robots.kinematics.cube_grasps import pregrasp_pose
from robots.kinematics.ik_solution import OpwSolutions
from robots.selection.decision_function import accel_weights, decision_value
from robots.selection.evaluator import Evaluator
from robots.selection.selection_result import EvaluationInput, RobotInput
from tests.reference.collision_risk_reference import transfer_time
from tests.reference.dexterity_index_reference import DexterityStep, dexterity_index_reference

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ReferenceRobot:
    """One robot's indices for its best grasp, as :class:`~robots.selection.selection_result.RobotEvaluation`."""

    grasp: int | None
    RJ: float
    J_bar: Array
    """(6,)"""
    Phi: float
    CR: float
    t_imp_s: float
    t_transf_s: float
    availability: float
    Reval: float
    Q: float
    reason: str | None


@dataclass(frozen=True)
class ReferenceResult:
    selected: str | None
    robots: dict[str, ReferenceRobot]


@dataclass(frozen=True)
class _Candidate:
    grasp: int
    reachable_now: bool
    J_bar: Array
    RJ: float
    Phi: float
    singular: bool
    t_imp: float
    t_transf: float


def _joint_limit_loop(theta: Array, lower: Array, upper: Array, d_prime: Array, b: float) -> tuple[Array, float]:
    """Eqs. (1)–(2) and RJ, one joint and point at a time. theta (k+1, 6) [rad], NaN rows unreachable."""
    n_pts = theta.shape[0]
    J_bar = np.zeros(6)
    w_sum = sum(1.0 / (t + 1.0) for t in range(n_pts))
    for j in range(6):
        acc = 0.0
        for t in range(n_pts):
            row = theta[t]
            if any(math.isnan(float(x)) for x in row):
                continue  # no IK: J_eval = 0
            lo = float(lower[j]) + float(d_prime[t, j])
            up = float(upper[j]) - float(d_prime[t, j])
            if up <= lo:
                continue  # empty tightened range
            th = float(row[j])
            dist = 2.0 * min(th - lo, up - th) / (up - lo)
            dist = min(max(dist, 0.0), 1.0)
            J_eval = ((1.0 - math.cos(math.pi * dist)) / 2.0) ** (1.0 / b)  # Eq. (1)
            acc += J_eval / (t + 1.0)  # Eq. (2), w_t = 1/(t+1)
        J_bar[j] = acc / w_sum
    RJ = 1.0
    for j in range(6):
        RJ *= float(J_bar[j])
    return J_bar, RJ


def evaluate_reference(ev: Evaluator, inp: EvaluationInput) -> ReferenceResult:
    """The indices, Q and Rsel that ``ev.evaluate(inp)`` will return, computed with plain loops (slow)."""
    cell = ev.cell
    m = cell.method
    k, N, M = m.prediction.horizon_steps, m.dexterity.samples_next, m.dexterity.samples_current
    T_s = m.timing.selection_period_s
    pred = copy.deepcopy(ev.predictor).predict(inp.trajectory)
    std = pred.std.copy()
    std[0] = 0.0
    positions = pred.positions.copy()
    quats = pred.orientations_wxyz.copy()
    T_now = np.asarray(inp.T_world_object, dtype=np.float64)
    positions[0] = T_now[:3, 3]
    quats[0] = matrix_to_quat(T_now[:3, :3])
    T_means = [T_now] + [pose_matrix(positions[i], quats[i]) for i in range(1, k + 1)]
    cs = m.dexterity.coverage_sigmas
    tgt = [sample_distribution(positions[i], quats[i], std[i], N, coverage_sigmas=cs) for i in range(1, k + 1)]
    src = [sample_distribution(positions[i], quats[i], std[i], M, coverage_sigmas=cs) for i in range(1, k)]
    d_prime = ev.joint_deviation.std()
    robots = {r.robot_id: r for r in inp.robots}

    per_robot: dict[str, list[_Candidate]] = {}
    for r in inp.robots:
        if r.faulted:
            continue
        grasps = ev.candidate_grasps(r, inp)
        if grasps:
            per_robot[r.robot_id] = [
                _candidate(ev, r, g, robots, inp, T_means, tgt, src, std, d_prime, T_s) for g in grasps
            ]

    T_max = m.collision.t_max_s
    active_id = inp.active_id
    t_imp_active = per_robot[active_id][0].t_imp if active_id in per_robot else T_max

    def availability(c: _Candidate, is_active: bool) -> float:
        if not math.isfinite(c.t_transf):
            return -1.0
        if is_active:
            return 1.0
        if t_imp_active > 0.0:
            return max(1.0 - c.t_transf / t_imp_active, -1.0)  # Eq. (9)
        return -1.0 if c.t_transf > 0.0 else 1.0

    # Eq. (10)'s denominator: T_max, or the largest t'_imp of the candidates that pass every other test (else of
    # all)
    every = [c.t_imp for cands in per_robot.values() for c in cands]
    eligible = [
        c.t_imp
        for rid, cands in per_robot.items()
        for c in cands
        if c.reachable_now and c.RJ > 0.0 and c.Phi > 0.0 and availability(c, rid == active_id) >= 0.0
    ]
    t_imp_top = max(eligible) if eligible else max(every, default=0.0)
    if m.collision.cr_scale == "horizon":
        t_imp_top = T_max
    A, _ = accel_weights(pred.acceleration, m.selection)
    histories = copy.deepcopy(ev.reval_histories)
    out: dict[str, ReferenceRobot] = {}
    for r in inp.robots:
        cands = per_robot.get(r.robot_id)
        if cands is None:
            why = f"faulted: {r.fault_reason or 'backend fault'}" if r.faulted else "no free grasp"
            out[r.robot_id] = ReferenceRobot(None, 0.0, np.zeros(6), 0.0, 0.0, 0.0, math.inf, -1.0, 0.0, 0.0, why)
            continue
        is_active = r.robot_id == active_id
        best: tuple[float, int, float, float, float] | None = None
        for j, c in enumerate(cands):
            CR = min(c.t_imp / t_imp_top, 1.0) if t_imp_top > 0.0 else 0.0  # Eq. (10)
            Av = availability(c, is_active)
            Reval = c.RJ * c.Phi * CR  # Eq. (11)
            score = Reval if Av >= 0.0 else -1.0 + Reval * 1e-3
            if best is None or score > best[0]:
                best = (score, j, CR, Av, Reval)
        assert best is not None
        _, j, CR, Av, Reval = best
        c = cands[j]
        reason: str | None = None
        if not c.reachable_now:
            reason = "unreachable"
        elif c.RJ <= 0.0:
            reason = f"joint limit J{int(np.argmin(c.J_bar)) + 1}"
        elif c.Phi <= 0.0:
            reason = "singularity" if c.singular else "dexterity"
        elif CR <= 0.0:
            reason = "collision"
        elif Av < 0.0:
            reason = "cannot take over in time"
        if reason is not None and reason != "cannot take over in time":
            Reval = 0.0
        out[r.robot_id] = ReferenceRobot(
            c.grasp, c.RJ, c.J_bar, c.Phi, CR, c.t_imp, c.t_transf, Av, Reval, 0.0, reason
        )

    # Eqs. (12)–(13)
    k_hyst = m.selection.hysteresis_k if not m.selection.auto_hysteresis else ev.hysteresis_k(inp.time_s)
    selected, best_q = None, -math.inf
    for r in inp.robots:
        e = out[r.robot_id]
        histories[r.robot_id].append(inp.time_s, e.Reval)
        slope = histories[r.robot_id].slope(cycles=m.selection.slope_cycles)
        Q = decision_value(e.Reval, slope, A=A, k_i=k_hyst if r.robot_id == active_id else 1.0)
        out[r.robot_id] = ReferenceRobot(**{**e.__dict__, "Q": Q})
        if e.reason is None and e.Reval > 0.0 and (best_q < Q or (best_q == Q and r.robot_id == active_id)):
            selected, best_q = r.robot_id, Q
    return ReferenceResult(selected=selected, robots=out)


def _candidate(
    ev: Evaluator,
    r: RobotInput,
    g: int,
    robots: dict[str, RobotInput],
    inp: EvaluationInput,
    T_means: list[Array],
    tgt: list,  # list[DistributionSamples]
    src: list,
    std: Array,
    d_prime: Array,
    T_s: float,
) -> _Candidate:
    cell = ev.cell
    m = cell.method
    d = m.dexterity
    arm = ev.arms[r.robot_id]
    k = len(T_means) - 1
    T_to = ev.T_tool_object[g]
    is_active = r.robot_id == inp.active_id

    # the branch the robot is on (on the object) or will be on after its approach (robots.kinematics.ik_branch)
    T_pre = pregrasp_pose(T_means[0], ev.T_object_tool[g], cell.object.pregrasp_standoff) @ T_to
    branch = _branch_of(
        arm.ik_all(T_means[0], T_to), arm.ik_all(T_pre, T_to), r.q, on_object=is_active or r.holding
    )

    on_object = is_active or r.holding
    q_from = np.asarray(r.q, dtype=np.float64) if on_object else arm.ik_all(T_means[0], T_to).q[0, max(branch, 0)]

    def solve(T: Array) -> tuple[Array, bool]:
        """On the branch, reached continuously from ``q_from`` (within π of it joint by joint)."""
        s = arm.ik_all(T, T_to)
        if branch < 0 or not s.valid[0, branch]:
            return np.full(6, np.nan), False
        q = s.q[0, branch].copy()
        if not all(abs(float(a) - float(b)) <= math.pi for a, b in zip(q, q_from, strict=True)):
            return np.full(6, np.nan), False
        return q, True

    def jac(q: Array, ok: bool) -> Array:
        return arm.object_jacobian(q if ok else np.zeros(6), T_to)

    # the current pose and the k means
    means = [solve(T) for T in T_means]
    if is_active:
        means[0] = (np.asarray(r.q, dtype=np.float64), True)
    theta = np.array([q if ok else np.full(6, np.nan) for q, ok in means])
    J_bar, RJ = _joint_limit_loop(theta, arm.q_lower, arm.q_upper, d_prime, m.joint_limits.b)

    # Eqs. (3)–(8): step i from Ω(p_i) (i = 0: the current pose) to the N samples of Ω(p_{i+1})
    steps = []
    for i in range(k):
        t = tgt[i]
        nq = [solve(pose_matrix(t.positions[n], t.quaternions[n])) for n in range(t.positions.shape[0])]
        n_ok = np.array([ok for _, ok in nq])
        n_smin = np.array(
            [
                float(np.linalg.svd(_scaled(jac(q, ok), d.characteristic_length, d.translation_only))[1][-1])
                if ok
                else 0.0
                for q, ok in nq
            ]
        )
        core = ev.singularity_guard == "core"
        next_guard = guard_core(t.offsets, std[i + 1]) if core else None
        if i == 0:
            q0, ok0 = means[0]
            Js, oks = [jac(q0, ok0)], [ok0]
            pos, quat, dens = T_means[0][None, :3, 3], matrix_to_quat(T_means[0][:3, :3])[None], np.ones(1)
            guard = np.ones(1, dtype=bool) if core else None
        else:
            s = src[i - 1]
            sq = [solve(pose_matrix(s.positions[n], s.quaternions[n])) for n in range(s.positions.shape[0])]
            Js, oks = [jac(q, ok) for q, ok in sq], [ok for _, ok in sq]
            pos, quat, dens = s.positions, s.quaternions, s.densities
            guard = guard_core(s.offsets, std[i]) if core else None
        steps.append(
            DexterityStep(
                jacobians=np.array(Js)[None],
                positions=pos,
                quaternions=quat,
                densities=dens,
                valid=np.array(oks)[None],
                next_positions=t.positions,
                next_quaternions=t.quaternions,
                next_densities=t.densities,
                next_valid=n_ok[None],
                next_sigma_min=n_smin[None],
                next_std=std[i + 1],
                guard=guard,
                next_guard=next_guard,
            )
        )
    dex = dexterity_index_reference(
        steps,
        L=d.characteristic_length,
        psi_ref=ev.psi_ref(r.robot_id),
        sigma_threshold=d.sigma_threshold,
        translation_only=d.translation_only,
        weights=d.horizon_weights,
    )

    # §D: per-link distances now and at p_1, then t'_imp per link
    q_act = means[0][0] if means[0][1] else np.zeros(6)
    q_next = means[1][0] if means[1][1] else q_act
    d_act = _link_distances(ev, r.robot_id, q_act, robots, T_means[0])
    d_next = _link_distances(ev, r.robot_id, q_next, robots, T_means[1])
    c = m.collision
    t_imp = c.t_max_s
    for a, b in zip(d_act, d_next, strict=True):
        v = (a - b) / T_s  # v_appro [m/s]
        tj = 0.0 if a <= 0.0 else (min(a / v, c.t_max_s) if v > 0.0 else c.t_max_s)
        t_imp = min(t_imp, tj)
    if not means[0][1]:
        t_imp = 0.0

    if is_active:
        t_transf = 0.0
    else:
        q_pre, ok_pre = solve(T_pre)
        if ok_pre and means[0][1] and r.grasp is None and not r.holding:
            # the approach with open jaws: pre-grasp and grasp, fingers against the line of sight too
            moving = [i for i, cap in enumerate(arm.capsules) if cap.role.moves]
            for q_open in (q_pre, q_act):
                seg = arm.capsule_segments(q_open[None], jaw_width=None)[:, moving]
                ld = ev.scene.link_distances(seg, arm.capsule_radii[moving], T_world_object=T_means[0])
                if float(ld.distance.min()) < c.safety_distance:
                    ok_pre = False
        t_transf = (
            transfer_time(r.q, q_pre, q_act, arm.v_max, collision=c, gripper=cell.gripper)
            if ok_pre and means[0][1]
            else math.inf
        )
    return _Candidate(
        grasp=g,
        reachable_now=means[0][1],
        J_bar=J_bar,
        RJ=RJ,
        Phi=float(dex.Phi[0]),
        singular=bool(dex.singular[0]),
        t_imp=float(t_imp),
        t_transf=float(t_transf),
    )


def _branch_of(now: OpwSolutions, pre: OpwSolutions, q: Array, *, on_object: bool) -> int:
    """The branch (0..7, −1: none) of one candidate, one branch at a time: on the object, the valid branch
    nearest the measured ``q`` now; free, the branch valid at both the pre-grasp and the grasp whose
    pre-grasp is nearest ``q`` (without one, the branch nearest ``q`` at the grasp)."""

    def nearest(ok: list[bool], qs: Array) -> int:
        best, best_d = -1, math.inf
        for b in range(8):
            if ok[b]:
                d_b = float(np.sum((qs[b] - q) ** 2))
                if d_b < best_d:
                    best, best_d = b, d_b
        return best

    grasp_ok = [bool(v) for v in now.valid[0]]
    if on_object:
        return nearest(grasp_ok, now.q[0])
    b = nearest([grasp_ok[i] and bool(pre.valid[0, i]) for i in range(8)], pre.q[0])
    return b if b >= 0 else nearest(grasp_ok, now.q[0])


def _scaled(J: Array, L: float, translation_only: bool) -> Array:
    return J[:3] if translation_only else np.diag([1.0, 1.0, 1.0, L, L, L]) @ J


def _link_distances(
    ev: Evaluator, robot_id: str, q: Array, robots: dict[str, RobotInput], T_object: Array
) -> list[float]:
    """Per moving link of one configuration: distance minus its margin [m] (scene, line of sight, other arms)."""
    cell = ev.cell
    c = cell.method.collision
    arm = ev.arms[robot_id]
    moving = [i for i, cap in enumerate(arm.capsules) if cap.role.moves]
    fingers = [moving.index(i) for i, cap in enumerate(arm.capsules) if cap.role is CapsuleRole.FINGER]
    S = arm.capsule_segments(q[None], jaw_width=cell.object.size)[:, moving]
    radii = arm.capsule_radii[moving]
    others = {}
    grippers = []
    for oid, o in robots.items():
        if oid == robot_id:
            continue
        oarm = ev.arms[oid]
        seg = oarm.capsule_segments(o.q[None], jaw_width=cell.object.size if o.holding else None)[0]
        for i, cap in enumerate(oarm.capsules):
            if cap.role.is_gripper:
                grippers.append((seg[i], float(oarm.capsule_radii[i])))
        body = [i for i, cap in enumerate(oarm.capsules) if not cap.role.is_gripper]
        others[oid] = (seg[body], oarm.capsule_radii[body])
    ld = ev.scene.link_distances(S, radii, T_world_object=T_object, others=others, exclude_links_from_los=fingers)
    out = []
    for j in range(len(moving)):
        dj = float(ld.distance[0, j]) - c.safety_distance
        for gseg, grad in grippers:
            cd = float(capsule_distances(S[0, j], float(radii[j]), gseg, grad).distance)
            dj = min(dj, cd - c.handover_safety_distance)
        out.append(dj)
    return out
