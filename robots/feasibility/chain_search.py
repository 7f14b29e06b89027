"""The chain search: how far along a task chained handovers can carry the object at a given rate.

The object starts with the cell's initial holder on any hold window (:class:`BranchTrack`) that contains the
task's start (only ``object.initial_grasp`` when the cell sets one). A handover from a holder on track ``T``
(arm A) to another arm B on track ``T'`` (a grasp on another face), started at sample ``s0``, takes the
phases of :class:`HandoverTiming` at the task's rate, in samples ``n_in`` (approach + grasp), ``n_both``,
``n_out`` (release + retreat):

- B can grasp on ``T'`` over ``[s0, s_g]``, ``s_g = s0 + n_in``, and holds on ``T'`` from then on;
- A holds on ``T`` until ``s_r = s_g + n_both`` and can release on ``T`` over ``[s_r, s_end]``,
  ``s_end = s_r + n_out`` (release, and the retreat when it follows the moving object as the handover code
  does it now: :attr:`HandoverTiming.retreat_coupled`);
- the two arms keep their margins from each other over ``[s0, s_end]`` (gripper–gripper pairs the handover
  margin, every other pair the safety distance; B's jaws open until ``s_g``, A's from ``s_r``), both measured
  at their grasp configurations.

B is then the holder; the next handover can start once the retreat is over (``s_r + n_end``). A holder on a
track reaching sample ``i`` carries the object to ``i``; holding longer on a track is never worse, so the
search keeps the earliest entry into each track (Dijkstra over tracks). The limit is the farthest sample any
reachable track reaches.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.collision.segment_distance import capsule_surface_distances
from robots.feasibility.branch_tracks import BranchTrack
from robots.feasibility.handover_timing import HandoverTiming
from robots.kinematics.arm_model import ArmModel

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class ChainLink:
    """One hold of the chain: an arm on a track from ``entry`` (sample) until the next handover or the end."""

    track: int
    """Index into the searched tracks."""
    entry: int
    """Sample from which this arm alone holds (0 for the first)."""
    handover_start: int | None
    """Sample at which the handover that brought the object to this track started (None for the first)."""


@dataclass(frozen=True)
class ChainResult:
    """The farthest chain found."""

    reach: int
    """Last sample reached (the limit is ``progress[reach]``); −1: the initial holder cannot hold at all."""
    links: tuple[ChainLink, ...]
    """The holds of that chain in order."""
    complete: bool
    """The chain reaches the task's last sample."""


def handover_samples(timing: HandoverTiming, *, rate: float, step: float) -> tuple[int, int, int, int]:
    """(n_in, n_both, n_out, n_end) samples of a handover's phases at ``rate`` [unit/s], samples ``step``
    apart: approach + grasp, both hold, what the outgoing arm must follow with its jaws open (release, and the
    retreat when coupled), release + retreat (after which the next handover can start)."""

    def n(t_s: float) -> int:
        return max(1, math.ceil(rate * t_s / step - 1e-9))

    return (
        n(timing.incoming_open_s),
        n(timing.both_hold_s),
        n(timing.outgoing_open_s),
        n(timing.release_s + timing.retreat_s),
    )


class Clearance:
    """Whether two arms on two tracks keep their margins from each other, per sample and jaw state."""

    def __init__(
        self, tracks: Sequence[BranchTrack], arms: dict[str, ArmModel], *, object_size: float,
        safety_distance: float, handover_safety_distance: float,
    ) -> None:  # fmt: skip
        self._tracks = tracks
        self._arms = arms
        self._size = object_size
        self._safety = safety_distance
        self._handover = handover_safety_distance
        self._segments: dict[tuple[int, bool], Array] = {}
        self._ok: dict[tuple[int, bool, int, bool], BoolArray] = {}

    def segments(self, t: int, jaws_open: bool) -> Array:
        key = (t, jaws_open)
        s = self._segments.get(key)
        if s is None:
            tr = self._tracks[t]
            arm = self._arms[tr.robot_id]
            s = arm.capsule_segments(tr.q) if jaws_open else arm.capsule_segments(tr.q, jaw_width=self._size)
            self._segments[key] = s
        return s

    def ok(self, ta: int, a_open: bool, tb: int, b_open: bool, lo: int, hi: int) -> BoolArray:
        """(hi − lo + 1,) samples lo..hi (inclusive) where track ``ta``'s arm and track ``tb``'s keep margins.

        Computed once per pair and jaw states over the two tracks' whole overlap (searches over the same tracks
        ask for the same pairs again and again), then sliced."""
        A, B = self._tracks[ta], self._tracks[tb]
        key = (ta, a_open, tb, b_open)
        full = self._ok.get(key)
        lo0, hi0 = max(A.start, B.start), min(A.stop, B.stop)
        if full is None:
            full = self._ok_over(ta, a_open, tb, b_open, lo0, hi0)
            self._ok[key] = full
        return full[lo - lo0 : hi - lo0 + 1]

    def _ok_over(self, ta: int, a_open: bool, tb: int, b_open: bool, lo: int, hi: int) -> BoolArray:
        A, B = self._tracks[ta], self._tracks[tb]
        arm_a, arm_b = self._arms[A.robot_id], self._arms[B.robot_id]
        sa = self.segments(ta, a_open)[lo - A.start : hi - A.start + 1]
        sb = self.segments(tb, b_open)[lo - B.start : hi - B.start + 1]
        d = capsule_surface_distances(
            sa[:, :, None], arm_a.capsule_radii[None, :, None], sb[:, None, :], arm_b.capsule_radii[None, None, :]
        )  # (m, ca, cb)
        ga = np.array([c.role.is_gripper for c in arm_a.capsules])
        gb = np.array([c.role.is_gripper for c in arm_b.capsules])
        margin = np.where(ga[:, None] & gb[None, :], self._handover, self._safety)
        return np.asarray(np.all(d >= margin[None], axis=(1, 2)))


def _runs_all(flags: BoolArray) -> Array:
    """Prefix sums (len + 1,) of ``flags``: all of flags[a..b] ⇔ c[b + 1] − c[a] == b − a + 1."""
    return np.concatenate([[0], np.cumsum(flags.astype(np.int64))])


class HandoverStarts:
    """Where, over a set of tracks, a handover from one track's arm to another's can start (the module doc's
    tests: B grasps, A releases, both keep their margins)."""

    def __init__(
        self, tracks: Sequence[BranchTrack], arms: dict[str, ArmModel], *, face_of_grasp: Sequence[int],
        phases: tuple[int, int, int, int], object_size: float, safety_distance: float,
        handover_safety_distance: float, clearance: Clearance | None = None,
    ) -> None:  # fmt: skip
        self.tracks = tracks
        self.face_of_grasp = face_of_grasp
        self.n_in, self.n_both, self.n_out, self.n_end = phases
        self.n_total = self.n_in + self.n_both + self.n_out
        self.n_next = self.n_in + self.n_both + max(self.n_out, self.n_end)
        """Handover start → the next handover may start, and the incoming arm alone holds [samples]."""
        self._clearance = clearance if clearance is not None else Clearance(
            tracks, arms, object_size=object_size, safety_distance=safety_distance,
            handover_safety_distance=handover_safety_distance,
        )  # fmt: skip
        self._grasp_sums = [_runs_all(t.grasp_release) for t in tracks]
        self._starts: dict[tuple[int, int], npt.NDArray[np.int64]] = {}
        self._followers: dict[int, list[int]] = {}
        self._follower_sets: dict[int, frozenset[int]] = {}

    def can_follow(self, k: int, k2: int) -> bool:
        """Track ``k2`` can take the object from track ``k`` at all (another arm, another face, long enough
        for a handover, overlapping)."""
        return k2 in self._followers_set(k)

    def followers(self, k: int) -> list[int]:
        """The tracks that can take the object from track ``k`` (:meth:`can_follow`), in index order."""
        got = self._followers.get(k)
        if got is None:
            T = self.tracks[k]
            got = [
                k2
                for k2, T2 in enumerate(self.tracks)
                if T2.robot_id != T.robot_id
                and self.face_of_grasp[T2.grasp] != self.face_of_grasp[T.grasp]
                and T2.stop - T2.start >= self.n_total
                and min(T.stop, T2.stop) - max(T.start, T2.start) >= self.n_total
            ]
            self._followers[k] = got
        return got

    def _followers_set(self, k: int) -> frozenset[int]:
        got = self._follower_sets.get(k)
        if got is None:
            got = frozenset(self.followers(k))
            self._follower_sets[k] = got
        return got

    def starts(self, k: int, k2: int, lo: int, hi: int) -> npt.NDArray[np.int64]:
        """The samples s0 in [lo, hi] (clipped to both tracks) at which a handover from track ``k`` to track
        ``k2`` can start, increasing (computed once per pair over the tracks' overlap, then sliced)."""
        full = self._starts.get((k, k2))
        if full is None:
            full = self._starts_over(k, k2, 0, max(self.tracks[k].stop, self.tracks[k2].stop))
            self._starts[(k, k2)] = full
        return full[np.searchsorted(full, lo) : np.searchsorted(full, hi, side="right")]

    def _starts_over(self, k: int, k2: int, lo: int, hi: int) -> npt.NDArray[np.int64]:
        T, T2 = self.tracks[k], self.tracks[k2]
        n_in, n_both, n_out = self.n_in, self.n_both, self.n_out
        lo = max(lo, T.start, T2.start)
        hi = min(hi, min(T.stop, T2.stop) - self.n_total)  # the last s0
        if hi < lo:
            return np.zeros(0, dtype=np.int64)
        s0 = np.arange(lo, hi + 1)
        sg, sr = s0 + n_in, s0 + n_in + n_both
        send = sr + n_out
        c2, c1 = self._grasp_sums[k2], self._grasp_sums[k]
        ok = (c2[sg - T2.start + 1] - c2[s0 - T2.start]) == n_in + 1  # B grasps over [s0, s_g]
        ok &= (c1[send - T.start + 1] - c1[sr - T.start]) == n_out + 1  # A releases over [s_r, s_end]
        if not ok.any():
            return s0[ok]
        span_lo, span_hi = lo, hi + self.n_total
        # margins between the two arms: B open & A closed, both closed, B closed & A open
        c_in = _runs_all(self._clearance.ok(k, False, k2, True, span_lo, span_hi))
        c_both = _runs_all(self._clearance.ok(k, False, k2, False, span_lo, span_hi))
        c_out = _runs_all(self._clearance.ok(k, True, k2, False, span_lo, span_hi))
        o = span_lo
        ok &= (c_in[sg - o] - c_in[s0 - o]) == n_in  # [s0, s_g)
        ok &= (c_both[sr - o] - c_both[sg - o]) == n_both  # [s_g, s_r)
        ok &= (c_out[send + 1 - o] - c_out[sr - o]) == n_out + 1  # [s_r, s_end]
        return s0[ok]


def _left_at(
    tracks: Sequence[BranchTrack], came_from: Mapping[int, tuple[int, int]], k: int, robot_id: str,
    hs: HandoverStarts,
) -> tuple[Array, int] | None:  # fmt: skip
    """Where (joints [rad]) and when (sample its retreat ends) ``robot_id`` last left the object along the chain
    that reached track ``k``; None when it has not held it in that chain."""
    while k in came_from:
        k_prev, first = came_from[k]
        T = tracks[k_prev]
        if T.robot_id == robot_id:
            s_rel = first + hs.n_in + hs.n_both + hs.n_out
            return T.q[min(s_rel, T.stop) - T.start], first + hs.n_next
        k = k_prev
    return None


def chain_search(
    tracks: Sequence[BranchTrack],
    arms: dict[str, ArmModel],
    *,
    face_of_grasp: Sequence[int],
    n_samples: int,
    phases: tuple[int, int, int, int],
    initial_holder: str | None = None,
    initial_grasp: int | None = None,
    object_size: float,
    safety_distance: float,
    handover_safety_distance: float,
    initial_entries: Mapping[int, int] | None = None,
    earliest_start: Mapping[int, int] | None = None,
    starts: HandoverStarts | None = None,
    travel_s: Callable[[str, Array, Array], Array] | None = None,
    sample_s: float = 0.0,
) -> ChainResult:
    """The farthest chain of handovers over ``tracks`` (see the module doc).

    ``face_of_grasp[g]``: the cube face of grasp g (two arms never share a face); ``n_samples``: samples of
    the task; ``phases``: :func:`handover_samples`. The chain starts with ``initial_holder`` (on
    ``initial_grasp`` when given) on every track starting at sample 0, or, with ``initial_entries``, on those
    tracks (index → the sample from which it holds alone). ``earliest_start[k]``: no handover to track ``k``
    starts before this sample (an idle arm must first get to its pre-grasp). ``starts``: a
    :class:`HandoverStarts` over the same tracks and phases, to share its caches between searches.

    ``travel_s(robot_id, q_from (6,), q_to (m, 6))``: the time [s] an arm needs from where it left the object
    to each configuration; with it (and ``sample_s``, the time between samples [s]) an arm handed the object
    back later in the chain must first travel from where its retreat ended to its next grasp: a handover to it
    starts no earlier than its retreat's end plus that time. Without it, it is ready at its retreat's end (as
    if it waited at its next pre-grasp: an upper bound).
    """
    hs = starts if starts is not None else HandoverStarts(
        tracks, arms, face_of_grasp=face_of_grasp, phases=phases, object_size=object_size,
        safety_distance=safety_distance, handover_safety_distance=handover_safety_distance,
    )  # fmt: skip
    earliest = earliest_start or {}
    entry: dict[int, int] = {}
    came_from: dict[int, tuple[int, int]] = {}
    heap: list[tuple[int, int]] = []
    if initial_entries is not None:
        for k, e in initial_entries.items():
            entry[k] = e
            heapq.heappush(heap, (e, k))
    else:
        for k, t in enumerate(tracks):
            if t.start == 0 and t.robot_id == initial_holder and initial_grasp in (None, t.grasp):
                entry[k] = 0
                heapq.heappush(heap, (0, k))
    best, best_k = -1, -1
    done: set[int] = set()
    while heap:
        e, k = heapq.heappop(heap)
        if k in done or e != entry[k]:
            continue
        done.add(k)
        T = tracks[k]
        if T.stop > best:
            best, best_k = T.stop, k
        for k2 in hs.followers(k):
            T2 = tracks[k2]
            if k2 in done:
                continue
            lo = max(e, earliest.get(k2, 0))
            if entry.get(k2, n_samples) <= max(lo, T.start, T2.start) + hs.n_next:
                continue
            s0 = hs.starts(k, k2, lo, n_samples)
            if s0.size and travel_s is not None:
                left = _left_at(tracks, came_from, k, T2.robot_id, hs)
                if left is not None:
                    q_left, s_free = left
                    need = travel_s(T2.robot_id, q_left, T2.q[s0 - T2.start])
                    s0 = s0[need <= (s0 - s_free) * sample_s]
            if not s0.size:
                continue
            first = int(s0[0])
            new_entry = first + hs.n_next
            if new_entry < entry.get(k2, n_samples):
                entry[k2] = new_entry
                came_from[k2] = (k, first)
                heapq.heappush(heap, (new_entry, k2))
    links: list[ChainLink] = []
    k = best_k
    while k >= 0:
        prev = came_from.get(k)
        links.append(ChainLink(k, entry[k], None if prev is None else prev[1]))
        k = -1 if prev is None else prev[0]
    links.reverse()
    return ChainResult(best, tuple(links), best == n_samples - 1)
