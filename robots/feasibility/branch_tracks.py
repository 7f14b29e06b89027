"""Hold windows on one continuous IK branch: the samples of :class:`GraspSamples` linked into tracks.

A track is a run of consecutive samples ``i = start..stop`` with one configuration each, every one able to
hold, each next one reached without a flip: per joint ``|q_{i+1} − q_i| ≤ min(v_max·Δt, BRANCH_STEP_RAD)``,
with ``Δt = Δs / rate`` the time the task takes between two samples at the operator's ``rate`` (so a track also
ends where following the task would need more than the joint speed limits). From one sample to the next a
track keeps its OPW branch when that branch qualifies, else takes the nearest one that does. Inside a track,
``grasp_release[k]`` says whether the arm can also grasp or release there: the grasp/release windows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.feasibility.arm_windows import BRANCH_STEP_RAD, N_BRANCHES, Blocked, GraspSamples

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class BranchTrack:
    """One hold window of one arm on one grasp, on one continuous branch."""

    robot_id: str
    grasp: int
    start: int
    """First sample index."""
    stop: int
    """Last sample index (inclusive)."""
    q: Array
    """(stop − start + 1, 6) the configuration at each sample [rad]."""
    grasp_release: BoolArray
    """(stop − start + 1,) it can also grasp or release there."""
    end_reason: str
    """Why the window ends ('' at the task's end)."""

    def grasp_runs(self) -> list[tuple[int, int]]:
        """The grasp/release windows: (first, last) sample indices (inclusive) of each run of ``grasp_release``."""
        g = np.concatenate([[False], self.grasp_release, [False]])
        d = np.diff(g.astype(np.int8))
        starts = np.flatnonzero(d == 1)
        stops = np.flatnonzero(d == -1) - 1
        return [(self.start + int(a), self.start + int(b)) for a, b in zip(starts, stops, strict=True)]


def branch_tracks(samples: GraspSamples, *, dt_s: float, v_max: Array) -> list[BranchTrack]:
    """The hold windows of ``samples`` (see the module doc); ``dt_s`` [s] between samples at the task's rate,
    ``v_max`` (6,) [rad/s] the arm's joint speed limits."""
    q = samples.q
    n = q.shape[0]
    can_hold = samples.hold == Blocked.OK  # (n, 8)
    step_max = np.minimum(np.asarray(v_max, dtype=np.float64) * dt_s, BRANCH_STEP_RAD)
    tracks: list[BranchTrack] = []
    # open tracks: branch index of their last sample, and their samples so far
    open_tracks: list[tuple[int, int, list[int]]] = []  # (start, branch, branches per sample)

    def close(start: int, branches: list[int], reason: str) -> None:
        stop = start + len(branches) - 1
        idx = np.arange(start, stop + 1)
        b = np.asarray(branches)
        tracks.append(
            BranchTrack(
                samples.robot_id,
                samples.grasp,
                start,
                stop,
                q[idx, b].copy(),
                samples.grasp_release[idx, b] == Blocked.OK,
                reason,
            )
        )

    for i in range(n):
        taken = np.zeros(N_BRANCHES, dtype=bool)
        still_open: list[tuple[int, int, list[int]]] = []
        for start, b, branches in open_tracks:
            dq = np.abs(q[i] - q[i - 1, b])  # (8, 6), NaN where no solution
            dq = np.where(np.isnan(dq), np.inf, dq)
            fits = can_hold[i] & ~taken & np.all(dq <= step_max, axis=1)
            if fits[b]:
                nb = b
            elif fits.any():
                nb = int(np.argmin(np.where(fits, dq.max(axis=1), np.inf)))
            else:
                if not can_hold[i, b]:
                    reason = samples.describe(i, b)
                else:
                    j = int(np.argmax(dq[b] / step_max))
                    reason = f"J{j + 1} too fast" if dq[b, j] <= BRANCH_STEP_RAD else "branch jump"
                close(start, branches, reason)
                continue
            taken[nb] = True
            branches.append(nb)
            still_open.append((start, nb, branches))
        for b_new in np.flatnonzero(can_hold[i] & ~taken):
            still_open.append((i, int(b_new), [int(b_new)]))
        open_tracks = still_open
    for start, _, branches in open_tracks:
        close(start, branches, "")
    tracks.sort(key=lambda t: (t.start, t.stop))
    return tracks


def dominant_tracks(tracks: list[BranchTrack] | tuple[BranchTrack, ...]) -> list[BranchTrack]:
    """``tracks`` without those another track of the same arm and grasp covers (a window at least as long, on
    which it can grasp or release wherever the first can): what a table or a plot needs to show."""
    keep: list[BranchTrack] = []
    for a in tracks:
        dominated = False
        for b in tracks:
            if b is a or b.robot_id != a.robot_id or b.grasp != a.grasp:
                continue
            if b.start > a.start or b.stop < a.stop:
                continue
            covers = bool(np.all(b.grasp_release[a.start - b.start : a.stop - b.start + 1] >= a.grasp_release))
            same = b.start == a.start and b.stop == a.stop and np.array_equal(b.grasp_release, a.grasp_release)
            if covers and (not same or id(b) < id(a)):
                dominated = True
                break
        if not dominated:
            keep.append(a)
    return keep


def track_at_start(tracks: Sequence[BranchTrack], robot_id: str, grasp: int | None, q: npt.ArrayLike) -> int:
    """The index of the track of ``robot_id`` on ``grasp`` (any when None) starting at sample 0 whose first
    configuration is nearest ``q`` (6,) [rad], within :data:`BRANCH_STEP_RAD` (the branch an arm at ``q`` is
    on); −1 when there is none."""
    q0 = np.asarray(q, dtype=np.float64)
    best, best_dq = -1, BRANCH_STEP_RAD
    for k, t in enumerate(tracks):
        if t.start == 0 and t.robot_id == robot_id and grasp in (None, t.grasp):
            dq = float(np.max(np.abs(t.q[0] - q0)))
            if dq <= best_dq:
                best, best_dq = k, dq
    return best
