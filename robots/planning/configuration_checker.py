"""Batched validity of joint configurations and straight joint edges for the path planner (§G).

A configuration ``q`` (6,) [rad] is valid when

- it is within ``[q_lower, q_upper]``, and
- every moving link capsule (all but ``base_link``, which is fixed to the table) is at least
  ``safety_distance`` [m] from the static obstacles, the camera's line of sight (when an object pose is
  given and the cell has a camera) and the other arms' capsules (fixed while planning):
  ``min_k d_k(q) ≥ safety_distance`` with ``d_k`` the distance of :meth:`CollisionScene.link_distances`.

An edge ``a → b`` is the straight joint line ``q(t) = a + t·(b − a)``, sampled so that no joint moves more
than ``resolution_rad`` between samples; all its samples are measured in ONE batched scene call.

Escape rule (the command guard's, :mod:`robots.safety.command_guard`): an edge that starts at a
configuration inside a margin (an arm pushed there) is allowed as long as, from sample to sample, nothing
inside its margin gets closer (by more than 1e-7 m), watched per capsule for the static scene and the line
of sight and per capsule pair for the other arms, as the guard does.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from robots.collision.segment_distance import capsule_distances
from robots.errors import InvalidInputError

if TYPE_CHECKING:
    from robots.collision.collision_scene import CollisionScene
    from robots.kinematics.arm_model import ArmModel

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

logger = logging.getLogger(__name__)

"""The capsule fixed to the table: it never moves, so it is not checked."""

APPROACH_EPS_M = 1e-7
"""Escape rule: a capsule inside its margin may not get closer by more than this per sample [m]."""


_COARSE_MIN_STRIDES = 4
"""Edges shorter than this many coarse strides are measured in one call (a call costs ~10 samples)."""


def interpolate_edge(q_from: Array, q_to: Array, resolution_rad: float, *, include_start: bool) -> Array:
    """Samples (k, 6) [rad] of the straight line ``q_from → q_to``, max joint step ≤ ``resolution_rad``.

    The last sample is exactly ``q_to``; ``include_start`` adds ``q_from`` as the first.
    """
    delta = q_to - q_from
    n = max(1, int(np.ceil(float(np.max(np.abs(delta))) / resolution_rad)))
    t = np.arange(0 if include_start else 1, n + 1, dtype=np.float64)[:, None] / n
    Q = q_from + t * delta
    Q[-1] = q_to
    return Q


class ConfigurationChecker:
    """Validity of configurations and edges of one arm in a fixed scene (the other arms frozen).

    Args:
        arm: the planned arm's model (limits, capsules).
        scene: the cell's collision scene (static obstacles, camera).
        safety_distance: smallest allowed capsule distance [m].
        resolution_rad: largest joint step between two checked samples of an edge [rad].
        coarse_stride: an edge is first measured at every ``coarse_stride``-th sample (1: all at once).
        others: the other arms' capsules by robot id: (segments (c, 2, 3) [m], radii (c,) [m]).
        T_world_object: (4, 4) the object's pose, for the camera's line of sight (None: no line of sight).
        jaw_width: the planned gripper's jaw gap [m] (None: the gripper's opening).
        exclude_links_from_los: capsule indices not measured against the line of sight.
    """

    def __init__(
        self,
        arm: ArmModel,
        scene: CollisionScene,
        *,
        safety_distance: float,
        resolution_rad: float,
        coarse_stride: int = 4,
        others: Mapping[str, tuple[npt.ArrayLike, npt.ArrayLike]] | None = None,
        T_world_object: npt.ArrayLike | None = None,
        jaw_width: float | None = None,
        exclude_links_from_los: Sequence[int] = (),
    ) -> None:
        self._arm = arm
        self._scene = scene
        self.safety_distance = float(safety_distance)
        self.resolution_rad = float(resolution_rad)
        self.coarse_stride = int(coarse_stride)
        self._others = dict(others or {})
        self._T_world_object = None if T_world_object is None else np.asarray(T_world_object, dtype=np.float64)
        self._los = self._T_world_object is not None and scene.line_of_sight_name is not None
        self._jaw_width = jaw_width
        names = [c.name for c in arm.capsules]
        self._moving = np.flatnonzero([c.role.moves for c in arm.capsules])
        """Indices of the measured capsules (all but the fixed one): the scene is asked about these only."""
        self._radii = np.asarray(arm.capsule_radii, dtype=np.float64)[self._moving]
        excluded = [int(i) for i in exclude_links_from_los]
        bad = [i for i in excluded if not 0 <= i < len(names)]
        if bad:
            raise InvalidInputError(
                "exclude_links_from_los", f"capsule indices {bad} out of range 0..{len(names) - 1}"
            )
        # the line-of-sight exclusions, renumbered among the measured capsules
        self._exclude = tuple(int(k) for k, i in enumerate(self._moving) if int(i) in excluded)
        self.n_checked = 0
        """Configurations measured so far (for throughput statistics)."""
        self.n_calls = 0
        """Batched scene calls so far."""

    # ------------------------------------------------------------------------------------------------------

    def distances(self, Q: npt.ArrayLike) -> Array:
        """(n, c_moving) distance [m] of each moving capsule to its nearest obstacle, for Q (n, 6) [rad]."""
        Qa = np.asarray(Q, dtype=np.float64)
        segments = self._arm.capsule_segments(Qa, jaw_width=self._jaw_width)[:, self._moving]
        result = self._scene.link_distances(
            segments,
            self._radii,
            T_world_object=self._T_world_object,
            others=self._others,
            include_line_of_sight=self._los,
            exclude_links_from_los=self._exclude if self._los else (),
        )
        self.n_checked += Qa.shape[0]
        self.n_calls += 1
        return np.asarray(result.distance, dtype=np.float64)

    def escape_distances(self, Q: npt.ArrayLike) -> Array:
        """(n, c + Σ c·c_o) the distances the guard's escape rule watches, for Q (n, 6) [rad]: per moving
        capsule the nearest static obstacle or line of sight, then per (capsule, other arm's capsule) pair."""
        Qa = np.asarray(Q, dtype=np.float64)
        segments = self._arm.capsule_segments(Qa, jaw_width=self._jaw_width)[:, self._moving]
        static = self._scene.link_distances(
            segments,
            self._radii,
            T_world_object=self._T_world_object,
            others=(),
            include_line_of_sight=self._los,
            exclude_links_from_los=self._exclude if self._los else (),
        ).distance
        columns = [np.asarray(static, dtype=np.float64)]
        for seg_o, rad_o in self._others.values():
            S_o = np.asarray(seg_o, dtype=np.float64)
            r_o = np.asarray(rad_o, dtype=np.float64)
            pairs = capsule_distances(
                segments[:, :, None], self._radii[None, :, None], S_o[None, None], r_o[None, None]
            ).distance  # (n, c, c_o)
            columns.append(pairs.reshape(Qa.shape[0], -1))
        self.n_checked += Qa.shape[0]
        self.n_calls += 1
        return np.concatenate(columns, axis=1)

    def within_limits(self, Q: npt.ArrayLike) -> BoolArray:
        """(n,) True where every joint of Q (n, 6) [rad] is within the arm's limits."""
        Qa = np.asarray(Q, dtype=np.float64)
        return np.all((Qa >= self._arm.q_lower) & (Qa <= self._arm.q_upper), axis=-1)

    def clear(self, D: Array) -> BoolArray:
        """(n,) True where every capsule distance of D (n, c) [m] is at least the safety distance."""
        return np.all(self.safety_distance <= D, axis=1)

    def valid(self, Q: npt.ArrayLike) -> BoolArray:
        """(n,) validity (limits and clearance, see module) of configurations Q (n, 6) [rad]."""
        Qa = np.asarray(Q, dtype=np.float64)
        ok = self.within_limits(Qa)
        if ok.any():
            ok[ok] = self.clear(self.distances(Qa[ok]))
        return ok

    # ------------------------------------------------------------------------------------------------------

    def edge_prefix(self, q_from: Array, q_to: Array, *, escape: bool = False) -> tuple[Array, int]:
        """Check the edge ``q_from → q_to``; return its samples (k, 6) and how many are reachable.

        ``q_from`` is taken as valid (a tree node) unless ``escape``: then it may be inside a margin and the
        escape rule applies from it (one call over all samples). The reachable count ``r`` (0..k) is the
        length of the longest prefix of samples that can be travelled from ``q_from``, ending on a VALID
        sample: ``samples[r − 1]`` is valid and every sample before it satisfies the rule. ``r == k`` means
        the whole edge is valid. Without ``escape`` see :meth:`edge_prefixes`.
        """
        if not escape:
            return self.edge_prefixes(q_from[None], q_to[None])[0]
        Q = interpolate_edge(q_from, q_to, self.resolution_rad, include_start=True)
        limit_end = self._limit_end(Q)
        return Q[1:], self._escape_prefix(Q[:limit_end]) if limit_end > 0 else 0

    def _limit_end(self, Q: Array) -> int:
        """Index of the first sample of Q (k, 6) outside the limits (k: none). A straight joint line leaves
        the box of limits at most once, so every sample before it is inside."""
        inside = self.within_limits(Q)
        return int(np.argmin(inside)) if not inside.all() else int(Q.shape[0])

    def edge_prefixes(self, q_from: Array, q_to: Array, *, lazy: bool = False) -> list[tuple[Array, int]]:
        """:meth:`edge_prefix` (no escape) of several edges ``q_from[i] → q_to[i]`` ((e, 6) each [rad]) at once.

        Every edge's samples go into the same (at most two) batched calls: the first measures every
        ``coarse_stride``-th sample of the long edges and every sample of the short ones (a blocked edge is
        usually found there, at a fraction of the cost); the second the remaining samples of each long edge
        before its first blocked coarse sample. Returns (samples (k_i, 6), reachable count) per edge.

        ``lazy``: only the first call, over every ``coarse_stride``-th sample and the last of every edge; the
        reachable count then ends on the last measured valid sample before the first measured invalid one.
        A lazy prefix is NOT checked at ``resolution_rad``: the caller must verify what it keeps.
        """
        stride = max(1, self.coarse_stride)
        edges = [
            interpolate_edge(a, b, self.resolution_rad, include_start=False)
            for a, b in zip(q_from, q_to, strict=True)
        ]
        ends = [self._limit_end(Q) for Q in edges]
        clear = [np.zeros(e, dtype=bool) for e in ends]
        if lazy:
            first = [
                np.unique(np.r_[np.arange(stride - 1, e, stride), e - 1]) if e else np.arange(0) for e in ends
            ]
            self._measure(edges, first, clear)
            out = []
            for Q, picks, c in zip(edges, first, clear, strict=True):
                ok = c[picks]
                n_ok = self._valid_prefix(ok)  # measured samples passed before the first blocked one
                out.append((Q, int(picks[n_ok - 1]) + 1 if n_ok else 0))
            return out
        long_edge = [stride > 1 and e >= _COARSE_MIN_STRIDES * stride for e in ends]
        first = [
            np.arange(stride - 1, e, stride) if lg else np.arange(e) for e, lg in zip(ends, long_edge, strict=True)
        ]
        self._measure(edges, first, clear)
        second: list[npt.NDArray[np.int64]] = []
        for i, picks in enumerate(first):
            if not long_edge[i]:
                second.append(np.arange(0))
                continue
            blocked = np.flatnonzero(~clear[i][picks])
            stop = int(picks[blocked[0]]) if blocked.size else ends[i]  # samples from here need no measuring
            second.append(np.setdiff1d(np.arange(stop), picks, assume_unique=True))
        self._measure(edges, second, clear)
        return [(Q, self._valid_prefix(c)) for Q, c in zip(edges, clear, strict=True)]

    def path_valid(self, waypoints: Array) -> bool:
        """Whether every sample of the straight segments of ``waypoints`` (m, 6) [rad] (max joint step
        ``resolution_rad``) after the first waypoint is valid: one batched call."""
        W = np.asarray(waypoints, dtype=np.float64)
        Q = np.concatenate(
            [interpolate_edge(a, b, self.resolution_rad, include_start=False) for a, b in itertools.pairwise(W)]
        )
        return bool(np.all(self.valid(Q)))

    def edges_valid(self, q_from: Array, q_to: Array, *, lazy: bool = False) -> BoolArray:
        """(e,) whether each whole edge ``q_from[i] → q_to[i]`` ((e, 6) each [rad]) is valid (start taken as
        valid); the batched calls of :meth:`edge_prefixes` (``lazy``: coarse samples only)."""
        return np.array([r == Q.shape[0] for Q, r in self.edge_prefixes(q_from, q_to, lazy=lazy)], dtype=bool)

    def _measure(self, edges: list[Array], picks: list[npt.NDArray[np.int64]], clear: list[BoolArray]) -> None:
        """Measure samples ``edges[i][picks[i]]`` of every edge in one call; write ``clear[i][picks[i]]``."""
        rows = [i for i in range(len(edges)) if picks[i].size]
        if not rows:
            return
        ok = self.clear(self.distances(np.concatenate([edges[i][picks[i]] for i in rows])))
        at = 0
        for i in rows:
            n = picks[i].size
            clear[i][picks[i]] = ok[at : at + n]
            at += n

    @staticmethod
    def _valid_prefix(clear: BoolArray) -> int:
        """Number of leading True entries of ``clear`` (n,)."""
        bad = np.flatnonzero(~clear)
        return int(bad[0]) if bad.size else int(clear.shape[0])

    def _escape_prefix(self, Q: Array) -> int:
        """Reachable count along samples Q (k + 1, 6) whose first row is the start (escape rule)."""
        D = self.escape_distances(Q)
        clear = self.clear(D)[1:]
        # sample i is allowed when every capsule (pair) inside its margin there is not closer than at i − 1,
        # watched as the guard does: capsule to the static scene, capsule to each capsule of another arm
        inside_margin = self.safety_distance > D[1:]
        closer = D[1:] < D[:-1] - APPROACH_EPS_M
        allowed = ~np.any(inside_margin & closer, axis=1)
        stop = self._valid_prefix(allowed)  # samples [0, stop) are allowed
        good = np.flatnonzero(clear[:stop])
        return int(good[-1]) + 1 if good.size else 0
