"""The chain look-ahead: the feasibility oracle run every cycle on the operator's extrapolated motion.

Beyond the paper (its future work on the handover itself, and issue 11). The paper's indices look k·T_s ahead
(0.72 s) and a handover takes longer; :mod:`robots.selection.time_to_trouble` sees when the active arm meets a
limit, but not whether the arm it would hand over to can grasp there, nor whether the active arm can open its
jaws at the moment it must release (about a turn of the cube, an open finger of a side face sweeps through the
camera's line of sight). Those are the oracle's tests (:mod:`robots.feasibility`), so the selection asks the
oracle, over a receding horizon:

1. the object's poses along the extrapolated motion (:mod:`robots.prediction.motion_extrapolation`), every
   ``lookahead_step_s`` up to ``chain_horizon_s`` at the operator's current speed (sample 0: now);
2. per arm and grasp, the hold and grasp/release windows there (:class:`ArmWindowSampler`, the service's IK,
   scene and guard margins), linked into continuous IK branches (:func:`branch_tracks`); the active arm on the
   track its measured joints are on;
3. the **options now**: a handover to another arm's track starting when that arm can be at its pre-grasp
   (:func:`travel_time_s` from its measured joints), checked with the oracle's handover test
   (:class:`HandoverStarts`: the incoming arm grasps over approach + close, both hold for T_s, the outgoing arm
   releases over open + retreat, the two keep their margins); each option's **reach**: how far the chain
   search (:func:`chain_search`) carries the object from there, within the horizon;
4. the reach if the handover waits ``lookahead_margin_s`` more (**reach_wait**).

The rule: when the best option now reaches farther than waiting, start that handover now (its arm, its grasp:
the grasp that keeps the chain going), if it meets the object within :data:`MEET_COMMIT_S`; a farther one waits
for a later plan. Otherwise Eq. (13) and its hysteresis decide as in the paper, but a
transfer it asks for starts only where the oracle's test passes now and loses no reach (``allowed``). When no
chain covers the horizon at the operator's speed, the same is planned at lower speeds (the phases take the same
time, the object moves less meanwhile): the fastest of :data:`SPEED_LADDER` that reaches farthest is the
operator's new speed scale ("slow down, don't stop").

Sample spacing: the horizon's poses are ``lookahead_step_s`` apart in time at the current speed, so a phase of
``t`` seconds at speed scale ``s`` spans ``ceil(s·t/step)`` samples (:func:`handover_samples`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.feasibility.arm_windows import BRANCH_STEP_RAD, ArmWindowSampler, GraspSamples
from robots.feasibility.branch_tracks import BranchTrack, branch_tracks, track_at_start
from robots.feasibility.chain_search import Clearance, HandoverStarts, chain_search, handover_samples
from robots.feasibility.handover_timing import HandoverTiming
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import grasp_faces, object_grasps

Array = npt.NDArray[np.float64]

SPEED_LADDER = (1.0, 0.7, 0.5, 0.35, 0.25)
"""Relative operator speeds tried, fastest first, when no chain covers the horizon at the current speed."""

RECOVERY = 1.25
"""A slowed operator is tried at this times its speed (at most 1) before the ladder: the scale recovers as soon
as the faster speed keeps the chain."""

SLOWDOWN_WITHIN_S = 8.0
"""The operator is slowed only when the chain ends sooner than this [s] (far ahead, the extrapolated motion is
a guess: a steady turn stays a turn, a hand's motion does not; the plan is made again every cycle)."""

MARGIN_WINDOW_S = 3.0
"""An option's dexterity margin is the smallest σ_min of its incoming arm over this long after the handover
starts [s] (the near part of the prediction, where it can be trusted)."""

MEET_COMMIT_S = 4.0
"""A handover starts (now, or when Eq. (13) asks) only if it meets the object within this [s]: a meeting
predicted farther out is a guess about the operator (a hand's motion curves; the extrapolation is a constant
twist), and a transfer under way is not re-planned. A farther option is left to a later plan: every cycle
re-plans, and the option comes back, nearer, if the operator goes where it was predicted. (random_1 committed
to a meeting 5.5 s out that never came; at 2 s the steady pipe orbit lost its chain, 720° → 542°: its far
meetings are right.)"""

TRAVEL_OVERHEAD_S = 0.15
"""Added to the joint-space time to the pre-grasp at the speed limits (the planned path's ramps and detours)."""


@dataclass(frozen=True)
class ArmState:
    """One arm as the chain look-ahead needs it."""

    robot_id: str
    q: Array
    """(6,) measured joints [rad]."""
    grasps: tuple[int, ...]
    """The grasps it may use (for the active arm: the one it holds first)."""


@dataclass(frozen=True)
class HandoverOption:
    """A handover that can start now."""

    robot_id: str
    grasp: int
    reach_s: float
    """How far (time at the planned speed) the chain carries the object after it, within the horizon [s]."""
    window_s: float
    """How long the incoming arm can then hold on that grasp and branch, within the horizon [s]."""
    q_branch: Array
    """(6,) the incoming arm's joints [rad] on the planned branch at the handover's start (the approach must
    end on this branch: its grasp and release windows are that branch's)."""
    T_world_object: Array
    """(4, 4) the object's predicted pose at the handover's start (where ``q_branch`` grasps it)."""
    meet_in_s: float = 0.0
    """When the object is predicted there, from the plan's cycle [s]."""
    sigma_min: float = 0.0
    """The incoming arm's smallest σ_min (the singularity guard's scaled object Jacobian, Eqs. 4–8) over the
    first :data:`MARGIN_WINDOW_S` of its hold [m/s per rad/s]: its distance from a singularity and the edge of
    its reach, which a misjudged extrapolation eats first."""


@dataclass(frozen=True)
class ChainPlan:
    """What the chain look-ahead says this cycle."""

    handover: HandoverOption | None
    """Start this handover now (waiting would lose reach); None: Eq. (13) decides."""
    allowed: Mapping[str, HandoverOption]
    """Per other arm, the handover Eq. (13) may start now (the oracle's test passes, no reach lost)."""
    reach_s: float
    """How far the best chain carries the object within the horizon [s]; ``inf``: the whole horizon."""
    hold_s: float
    """How long the active arm can keep holding on its branch [s] (``inf``: the whole horizon)."""
    hold_end: str
    """Why its window ends ('' when it lasts the horizon)."""
    speed_scale: float
    """The relative operator speed the plan is for (1: as now; < 1 slow down; > 1 may recover)."""
    horizon_s: float
    """The horizon at the planned speed [s]."""


def travel_time_s(q_from: Array, q_to: Array, v_max: Array) -> Array:
    """Joint-space time from ``q_from`` (6,) to each of ``q_to`` (m, 6) at the speed limits, plus
    :data:`TRAVEL_OVERHEAD_S` [s]."""
    return np.max(np.abs(np.asarray(q_to) - np.asarray(q_from)[None]) / np.asarray(v_max)[None], axis=1) + (
        TRAVEL_OVERHEAD_S
    )


class PlanCutShortError(Exception):
    """:meth:`ChainLookahead.plan` was stopped by its caller (``should_stop``) before it was done."""


class ChainLookahead:
    """Plans the handover chain over a receding horizon (see the module doc) for one cell."""

    def __init__(self, cell: CellConfig, arms: dict[str, ArmModel], *, margin_s: float) -> None:
        self.cell = cell
        self.arms = arms
        self.margin_s = float(margin_s)
        self.sampler = ArmWindowSampler(cell, arms, object_grasps(cell.object))
        self.face_of_grasp = grasp_faces(cell.object)
        self.timing = HandoverTiming.from_cell(cell)
        self._v_max = {rid: np.asarray(a.v_max, dtype=np.float64) for rid, a in arms.items()}
        self._track_cache: dict[bytes, list[BranchTrack]] = {}
        self._clearance_cache: dict[int, Clearance] = {}
        self._should_stop: Callable[[], bool] | None = None

    def plan(
        self,
        poses: Array,
        step_s: float,
        active: ArmState,
        others: Sequence[ArmState],
        *,
        previous_scale: float,
        min_scale: float,
        fine_samples: int | None = None,
        should_stop: Callable[[], bool] | None = None,
    ) -> ChainPlan:
        """The plan for the object's poses ``poses`` (n, 4, 4), ``step_s`` apart at the current speed (sample
        0: now), the active arm holding with ``active.grasps[0]``, ``others`` free (see the module doc).

        ``previous_scale``: the operator's speed scale now; the plan's ``speed_scale`` is relative to it and
        never takes it below ``min_scale`` (absolute) nor above 1. ``fine_samples``: only the first this many
        poses are evaluated each; beyond, every second one, and the one between takes its predecessor's
        windows (None: all). The far part only ranks the options (is there a successor after the next
        hold?); every decision falls in the near part, and the plan is made again every cycle.

        ``should_stop()``: asked between the steps of the plan (after the sampling, before each speed of the
        ladder and each option); True raises :class:`PlanCutShortError` (the caller's time is up: the next cycle's
        request waits, and a plan must never delay an answer)."""
        self._should_stop = should_stop
        n = poses.shape[0]
        index = np.arange(n)
        if fine_samples is not None and fine_samples < n:
            far = index[fine_samples:]
            index[fine_samples:] = far - (far - fine_samples) % 2
        unique, inverse = np.unique(index, return_inverse=True)
        sampled = poses[unique]
        samples = self.sampler.sample_grasps(active.robot_id, active.grasps, sampled)
        for o in others:
            samples += self.sampler.sample_grasps(o.robot_id, o.grasps, sampled)
        if unique.size < n:
            samples = [
                GraspSamples(
                    g.robot_id,
                    g.grasp,
                    g.q[inverse],
                    g.hold[inverse],
                    g.grasp_release[inverse],
                    g.detail[inverse],
                    g.sources,
                )
                for g in samples
            ]
        self._track_cache = {}
        self._clearance_cache = {}
        self._check_time()
        lowest = min_scale / previous_scale
        ladder = [min(RECOVERY, 1.0 / previous_scale)] if previous_scale < 1.0 else []
        ladder += [s for s in SPEED_LADDER if s > lowest + 1e-9]
        plans: dict[float, ChainPlan] = {}

        def at(s: float) -> ChainPlan:
            if s not in plans:
                self._check_time()
                plans[s] = self._plan_at(samples, poses, step_s, active, others, s)
            return plans[s]

        def progress(p: ChainPlan) -> float:
            return p.reach_s / p.horizon_s  # the fraction of the horizon's path (inf: all of it)

        for s in ladder[:2] if ladder and ladder[0] > 1.0 else ladder[:1]:
            if math.isinf(at(s).reach_s):
                return at(s)  # the fastest that keeps the chain over the horizon
        # no chain over the horizon at this speed: slowing down helps only if the slowest allowed speed does,
        # and only for trouble near enough that the extrapolation can be trusted
        fastest = at(ladder[0]) if ladder else at(1.0)
        if fastest.reach_s >= SLOWDOWN_WITHIN_S:
            return fastest
        floor = at(max(lowest, min(SPEED_LADDER)) if lowest <= 1.0 else 1.0)
        if progress(floor) <= progress(fastest) + 1e-9:
            return fastest
        for s in ladder:  # fastest first: the first that goes as far as the slowest
            if progress(at(s)) >= progress(floor) - 1e-9:
                return at(s)
        return floor

    # ------------------------------------------------------------------------------------------------------

    def _check_time(self) -> None:
        if self._should_stop is not None and self._should_stop():
            raise PlanCutShortError

    def _tracks(self, samples: Sequence[GraspSamples], dt: float) -> list[BranchTrack]:
        """Every hold window at ``dt`` [s] between samples; the same for every ``dt`` at which no joint's speed
        limit is tighter than :data:`BRANCH_STEP_RAD` (then only branch jumps end a window): computed once."""
        steps = {rid: np.minimum(v * dt, BRANCH_STEP_RAD) for rid, v in self._v_max.items()}
        key = b"".join(steps[rid].tobytes() for rid in sorted(steps))
        got = self._track_cache.get(key)
        if got is None:
            got = [t for smp in samples for t in branch_tracks(smp, dt_s=dt, v_max=self._v_max[smp.robot_id])]
            self._track_cache[key] = got
        return got

    def _ready_at(self, track: BranchTrack, q_from: Array, free_at: int, dt: float, n: int) -> int:
        """The first sample of ``track`` (from ``free_at`` on) that its arm, free at sample ``free_at`` at
        ``q_from``, can reach in time (:func:`travel_time_s`); ``n`` when none."""
        i = np.arange(max(track.start, free_at), track.stop + 1)
        need = self._travel(track.robot_id, q_from, track.q[i - track.start])
        fits = np.flatnonzero(need <= (i - free_at) * dt)
        return int(i[fits[0]]) if fits.size else n

    def _sigma_margin(self, track: BranchTrack, first: int, dt: float) -> float:
        """:attr:`HandoverOption.sigma_min` of a handover to ``track`` starting at sample ``first``."""
        i = np.arange(first, min(track.stop, first + math.ceil(MARGIN_WINDOW_S / dt)) + 1) - track.start
        Q = track.q[i]
        T_to = np.repeat(self.sampler.T_tool_object[track.grasp][None], Q.shape[0], axis=0)
        return float(np.min(self.sampler.sigma_min(self.arms[track.robot_id], Q, T_to)))

    def _travel(self, robot_id: str, q_from: Array, q_to: Array) -> Array:
        return travel_time_s(q_from, q_to, self._v_max[robot_id])

    def _plan_at(
        self,
        samples: Sequence[GraspSamples],
        poses: Array,
        step_s: float,
        active: ArmState,
        others: Sequence[ArmState],
        scale: float,
    ) -> ChainPlan:
        """The plan at relative speed ``scale``: sample i is ``i·step_s/scale`` seconds away."""
        n = poses.shape[0]
        dt = step_s / scale
        horizon = (n - 1) * dt
        tracks = self._tracks(samples, dt)

        def seconds(sample: int) -> float:
            return math.inf if sample >= n - 1 else sample * dt

        # the active arm: the track its measured joints are on
        k_act = track_at_start(tracks, active.robot_id, active.grasps[0], active.q)
        if k_act < 0:
            return ChainPlan(None, {}, 0.0, 0.0, "no branch here", scale, horizon)
        T_act = tracks[k_act]
        phases = handover_samples(self.timing, rate=scale, step=step_s)
        c = self.cell.method.collision
        clearance = self._clearance_cache.get(id(tracks))
        if clearance is None:  # the arms' margins do not depend on the speed: shared by the ladder's plans
            clearance = Clearance(
                tracks, self.arms, object_size=self.cell.object.size, safety_distance=c.safety_distance,
                handover_safety_distance=c.handover_safety_distance,
            )  # fmt: skip
            self._clearance_cache[id(tracks)] = clearance
        hs = HandoverStarts(
            tracks, self.arms, face_of_grasp=self.face_of_grasp, phases=phases, object_size=self.cell.object.size,
            safety_distance=c.safety_distance, handover_safety_distance=c.handover_safety_distance,
            clearance=clearance,
        )  # fmt: skip
        # per track of another arm: the first sample at which that arm can be at the pre-grasp
        q_of = {o.robot_id: o.q for o in others}
        earliest: dict[int, int] = {}
        for k, t in enumerate(tracks):
            q0 = q_of.get(t.robot_id)
            if q0 is not None:
                earliest[k] = self._ready_at(t, q0, 0, dt, n)
        wait = max(1, math.ceil(self.margin_s * scale / step_s))

        def search(initial: dict[int, int], starts: Mapping[int, int]) -> int:
            return chain_search(
                tracks, self.arms, face_of_grasp=self.face_of_grasp, n_samples=n, phases=phases,
                object_size=self.cell.object.size, safety_distance=c.safety_distance,
                handover_safety_distance=c.handover_safety_distance, initial_entries=initial,
                earliest_start=starts, starts=hs, travel_s=self._travel, sample_s=dt,
            ).reach  # fmt: skip

        reach_wait = search({k_act: 0}, {k: e + wait for k, e in earliest.items()})
        options: dict[str, HandoverOption] = {}
        best: HandoverOption | None = None
        for k2, e in earliest.items():
            if e >= n or not hs.can_follow(k_act, k2):
                continue
            self._check_time()
            s0 = hs.starts(k_act, k2, e, e + 1)
            if not s0.size:
                continue
            first = int(s0[0])
            entry = first + hs.n_next
            # the outgoing arm leaves from its release, and must travel to a later grasp of its own
            q_left = T_act.q[min(first + hs.n_in + hs.n_both + hs.n_out, T_act.stop)]
            after = dict(earliest)
            for k3, t3 in enumerate(tracks):
                if t3.robot_id == active.robot_id and t3.stop > entry:
                    after[k3] = self._ready_at(t3, q_left, entry, dt, n)
            reach = search({k2: entry}, after)
            T2 = tracks[k2]
            q2 = T2.q[first - T2.start]
            opt = HandoverOption(
                T2.robot_id, T2.grasp, seconds(reach), seconds(T2.stop), q2, poses[first], first * dt,
                self._sigma_margin(T2, first, dt),
            )  # fmt: skip
            prev = options.get(T2.robot_id)
            if prev is None or _rank(opt, dt, n) > _rank(prev, dt, n):
                options[T2.robot_id] = opt
            if best is None or _rank(opt, dt, n) > _rank(best, dt, n):
                best = opt
        best_reach = max(reach_wait, -1 if best is None else _sample(best.reach_s, dt, n))
        handover = best if best is not None and _sample(best.reach_s, dt, n) > reach_wait else None
        if handover is not None and handover.meet_in_s > MEET_COMMIT_S:
            handover = None  # a later plan starts it if the operator goes where it was predicted
        allowed = {
            rid: o
            for rid, o in options.items()
            if _sample(o.reach_s, dt, n) >= reach_wait and o.meet_in_s <= MEET_COMMIT_S
        }
        return ChainPlan(
            handover=handover,
            allowed=allowed,
            reach_s=seconds(best_reach),
            hold_s=seconds(T_act.stop),
            hold_end=T_act.end_reason,
            speed_scale=scale,
            horizon_s=horizon,
        )


def _rank(o: HandoverOption, dt: float, n: int) -> tuple[int, int, float]:
    """How options compare: the farther chain, then the longer hold of the incoming arm, then (on a tie,
    common when both last the horizon) the larger dexterity margin :attr:`HandoverOption.sigma_min`."""
    return (_sample(o.reach_s, dt, n), _sample(o.window_s, dt, n), o.sigma_min)


def _sample(seconds: float, dt: float, n: int) -> int:
    """The sample index of a time given by :class:`ChainPlan` (``inf``: the last)."""
    return n - 1 if math.isinf(seconds) else round(seconds / dt)


__all__ = [
    "MEET_COMMIT_S",
    "ArmState",
    "ChainLookahead",
    "ChainPlan",
    "HandoverOption",
    "PlanCutShortError",
    "travel_time_s",
]
