"""Collision-free joint-space paths for an arm's free moves: the handover's APPROACH leg and idle moves (§G).

The straight joint line from where an arm waits to the IK of its pre-grasp may pass within millimetres of an
obstacle (the pipe of ``config/pipe.yaml``), where the command guard refuses it. :class:`JointPathPlanner`
finds a path whose every configuration is valid (:mod:`robots.planning.configuration_checker`):

1. the straight line, when it is valid (2 waypoints);
2. otherwise RRT-Connect (Kuffner & LaValle, ICRA 2000) in joint space, the joint limits as bounds: two
   trees grown from the start and the goal; each iteration EXTENDs one tree toward a random sample (the
   other tree's root with probability ``goal_bias``) by at most ``extend_step_rad``, then CONNECTs the
   other tree greedily toward the new node; the trees swap roles every iteration. Both edges of an
   iteration go into the same batched scene call, and an edge blocked part way keeps its valid prefix
   (the greedy connect in one call). Lazy collision checking (``lazy``, default): while searching, edges
   are measured every ``coarse_stride``-th sample; when the trees meet, the path's unverified edges are
   measured at ``resolution_rad`` (one call per tree) and a failing edge is cut from its tree;
3. shortcut smoothing: ``shortcut_attempts`` random pairs of points along the path, in rounds of
   ``shortcut_batch`` checked together (screened coarsely, the chosen ones checked at ``resolution_rad``);
   each valid one replaces the path between its points by a straight line.

A returned path is valid at every sample of its segments spaced at most ``resolution_rad`` per joint. No
path within ``max_time_s`` → None (smoothing stops at the deadline and keeps what it has). Random numbers
come from ``numpy.random.default_rng(seed)`` drawn anew for each :meth:`JointPathPlanner.plan`, so a call is
deterministic as long as it does not reach the deadline.

Cost (``python -m benchmarks.bench_joint_path_planner``): a scene call costs ~0.8 ms plus ~60 µs per
configuration in the pipe cell, so the planner counts calls as much as configurations.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import numpy.typing as npt

from robots.errors import InvalidInputError
from robots.planning.configuration_checker import ConfigurationChecker
from robots.planning.joint_path import JointPath, path_length_rad
from robots.planning.path_timing import time_parameterize
from robots.planning.planning_budget import planning_clock

if TYPE_CHECKING:
    from robots.collision.collision_scene import CollisionScene
    from robots.kinematics.arm_model import ArmModel

__all__ = ["JointPath", "JointPathPlanner", "time_parameterize"]

Array = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)

OtherArmCapsules = tuple[npt.ArrayLike, npt.ArrayLike]
"""Another arm's capsules: (segments (c, 2, 3) world axes [m], radii (c,) [m])."""


class _Tree:
    """An RRT tree: nodes (n, 6) [rad], each node's parent index (−1 for the root), whether the edge from the
    parent is verified at full resolution, and whether the node is alive (a lazy edge that failed its
    verification removes its child and everything below it)."""

    def __init__(self, root: Array, capacity: int = 256) -> None:
        self.nodes = np.empty((capacity, 6))
        self.parent = np.full(capacity, -1, dtype=np.int64)
        self.verified = np.ones(capacity, dtype=bool)
        self.alive = np.ones(capacity, dtype=bool)
        self.nodes[0] = root
        self.size = 1

    def add(self, q: Array, parent: int, *, verified: bool) -> int:
        if self.size == self.nodes.shape[0]:
            self.nodes = np.concatenate([self.nodes, np.empty_like(self.nodes)])
            self.parent = np.concatenate([self.parent, np.full_like(self.parent, -1)])
            self.verified = np.concatenate([self.verified, np.ones_like(self.verified)])
            self.alive = np.concatenate([self.alive, np.ones_like(self.alive)])
        k = self.size
        self.nodes[k] = q
        self.parent[k] = parent
        self.verified[k] = verified
        self.alive[k] = True
        self.size += 1
        return k

    def nearest(self, q: Array) -> int:
        """Index of the living node nearest ``q`` (6,) (Euclidean joint distance)."""
        d2 = np.sum((self.nodes[: self.size] - q) ** 2, axis=1)
        d2[~self.alive[: self.size]] = np.inf
        return int(np.argmin(d2))

    def chain(self, i: int) -> list[int]:
        """Node indices from ``i`` back to the root."""
        out = []
        while i >= 0:
            out.append(i)
            i = int(self.parent[i])
        return out

    def kill(self, i: int) -> None:
        """Remove node ``i`` (not the root) and its descendants (children always come after their parent)."""
        self.alive[i] = False
        for k in range(i + 1, self.size):
            if not self.alive[self.parent[k]]:
                self.alive[k] = False


class _Shortcut(NamedTuple):
    """A candidate shortcut from arc length s1 to s2 [rad] (points p1 on segment k1, p2 on segment k2)."""

    saving: float
    s1: float
    s2: float
    k1: int
    k2: int
    p1: Array
    p2: Array


def _point_at(W: Array, cum: Array, s: float) -> tuple[int, Array]:
    """(segment index, point (6,)) at arc length ``s`` [rad] along waypoints W (m, 6) with lengths cum (m,)."""
    k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, W.shape[0] - 2))
    seg = cum[k + 1] - cum[k]
    t = 0.0 if seg <= 0.0 else (s - cum[k]) / seg
    return k, W[k] + min(max(t, 0.0), 1.0) * (W[k + 1] - W[k])


class JointPathPlanner:
    """Collision-free joint paths of one arm in a cell (see module).

    Args:
        arm: the planned arm's model (limits, capsules).
        scene: the cell's collision scene.
        safety_distance: smallest capsule distance to obstacles, line of sight and other arms [m]
            (the guard's ``safety_distance``).
        resolution_rad: largest joint step between two checked samples of an edge [rad].
        max_time_s: planning budget [s]; no path by then → None.
        seed: random seed; each ``plan`` call starts from it (deterministic).
        extend_step_rad: largest EXTEND step of RRT-Connect (Euclidean joint distance) [rad].
        goal_bias: probability of extending toward the other tree's root instead of a random sample [-].
        shortcut_attempts: random shortcuts tried on a found path [-].
        shortcut_batch: shortcuts checked together in one round (one or two batched calls) [-].
        lazy: RRT-Connect measures edges at every ``coarse_stride``-th sample and verifies the path found
            at ``resolution_rad`` (searching again in full if that fails); shortcuts are screened likewise.
        coarse_stride: edges are first measured at every ``coarse_stride``-th sample, then the rest (1: all
            samples in one call; see :meth:`ConfigurationChecker.edge_prefix`).
    """

    def __init__(
        self,
        arm: ArmModel,
        scene: CollisionScene,
        *,
        safety_distance: float,
        resolution_rad: float = 0.03,
        max_time_s: float = 0.15,
        seed: int = 0,
        extend_step_rad: float = 1.0,
        goal_bias: float = 0.1,
        shortcut_attempts: int = 18,
        shortcut_batch: int = 6,
        coarse_stride: int = 6,
        lazy: bool = True,
    ) -> None:
        if not (np.isfinite(safety_distance) and safety_distance >= 0.0):
            raise InvalidInputError("safety_distance", f"must be finite and ≥ 0 [m], got {safety_distance}")
        if not (np.isfinite(resolution_rad) and resolution_rad > 0.0):
            raise InvalidInputError("resolution_rad", f"must be positive [rad], got {resolution_rad}")
        if not (np.isfinite(max_time_s) and max_time_s > 0.0):
            raise InvalidInputError("max_time_s", f"must be positive [s], got {max_time_s}")
        if not (np.isfinite(extend_step_rad) and extend_step_rad > 0.0):
            raise InvalidInputError("extend_step_rad", f"must be positive [rad], got {extend_step_rad}")
        if not 0.0 <= goal_bias <= 1.0:
            raise InvalidInputError("goal_bias", f"must be in [0, 1], got {goal_bias}")
        if shortcut_attempts < 0:
            raise InvalidInputError("shortcut_attempts", f"must be ≥ 0, got {shortcut_attempts}")
        self.arm = arm
        self.scene = scene
        self.safety_distance = float(safety_distance)
        self.resolution_rad = float(resolution_rad)
        self.max_time_s = float(max_time_s)
        self.seed = int(seed)
        self.extend_step_rad = float(extend_step_rad)
        self.goal_bias = float(goal_bias)
        self.shortcut_attempts = int(shortcut_attempts)
        if shortcut_batch < 1:
            raise InvalidInputError("shortcut_batch", f"must be ≥ 1, got {shortcut_batch}")
        self.shortcut_batch = int(shortcut_batch)
        if coarse_stride < 1:
            raise InvalidInputError("coarse_stride", f"must be ≥ 1, got {coarse_stride}")
        self.coarse_stride = int(coarse_stride)
        self.lazy = bool(lazy)
        self.last_checker: ConfigurationChecker | None = None
        """The checker of the last :meth:`plan` call (its counters feed the benchmark)."""

    # ------------------------------------------------------------------------------------------------------

    def checker(
        self,
        *,
        others: Mapping[str, OtherArmCapsules] | None = None,
        T_world_object: npt.ArrayLike | None = None,
        jaw_width: float | None = None,
        exclude_links_from_los: Sequence[int] = (),
    ) -> ConfigurationChecker:
        """The validity checker ``plan`` uses for these options (for callers and tests that verify paths)."""
        return ConfigurationChecker(
            self.arm,
            self.scene,
            safety_distance=self.safety_distance,
            resolution_rad=self.resolution_rad,
            coarse_stride=self.coarse_stride,
            others=others,
            T_world_object=T_world_object,
            jaw_width=jaw_width,
            exclude_links_from_los=exclude_links_from_los,
        )

    def _check_q(self, q: npt.ArrayLike, name: str) -> Array:
        qa = np.asarray(q, dtype=np.float64)
        if qa.shape != (6,):
            raise InvalidInputError(name, f"expected shape (6,), got {qa.shape}")
        if not np.all(np.isfinite(qa)):
            raise InvalidInputError(name, "joint values must be finite")
        return qa.copy()

    def plan(
        self,
        q_start: npt.ArrayLike,
        q_goal: npt.ArrayLike,
        *,
        others: Mapping[str, OtherArmCapsules] | None = None,
        T_world_object: npt.ArrayLike | None = None,
        jaw_width: float | None = None,
        exclude_links_from_los: Sequence[int] = (),
        start_may_violate: bool = True,
        max_time_s: float | None = None,
    ) -> JointPath | None:
        """A valid path from ``q_start`` (6,) to ``q_goal`` (6,) [rad], or None (invalid goal, timeout).

        Args:
            q_start: where the arm is (its last command) [rad]; must be within the joint limits.
            q_goal: where it should go [rad]; outside the limits or inside a margin → None.
            others: the other arms' capsules by robot id, (segments (c, 2, 3) [m], radii (c,) [m]), frozen
                while planning.
            T_world_object: (4, 4) the object's pose, for the camera's line of sight (None: no line of sight).
            jaw_width: this arm's jaw gap [m] (None: the gripper's opening).
            exclude_links_from_los: this arm's capsule indices not measured against the line of sight.
            start_may_violate: a start inside a margin may be left along an edge on which no capsule inside
                its margin gets closer (the guard's rule); False: such a start gives None.
            max_time_s: this call's budget [s] (None: the planner's ``max_time_s``).

        Raises:
            InvalidInputError: a bad shape, a non-finite value, or a start outside the joint limits.
        """
        budget_s = self.max_time_s if max_time_s is None else float(max_time_s)
        t0 = planning_clock()
        deadline = t0 + budget_s
        qs = self._check_q(q_start, "q_start")
        qg = self._check_q(q_goal, "q_goal")
        check = self.checker(
            others=others,
            T_world_object=T_world_object,
            jaw_width=jaw_width,
            exclude_links_from_los=exclude_links_from_los,
        )
        self.last_checker = check
        if not bool(check.within_limits(qs[None])[0]):
            raise InvalidInputError("q_start", f"outside the joint limits: {qs}")
        both = check.distances(np.stack([qs, qg]))
        start_clear, goal_clear = (bool(c) for c in check.clear(both))
        if not (bool(check.within_limits(qg[None])[0]) and goal_clear):
            logger.info("%s: no path, the goal is outside the limits or inside a margin", self.arm.robot_id)
            return None
        if not start_clear and not start_may_violate:
            logger.info("%s: no path, the start is inside a margin", self.arm.robot_id)
            return None
        escape = not start_clear

        samples, reach = check.edge_prefix(qs, qg, escape=escape)
        if reach == samples.shape[0]:
            return self._result(np.stack([qs, qg]), t0)

        rng = np.random.default_rng(self.seed)
        W = self._rrt_connect(check, qs, qg, escape=escape, rng=rng, deadline=deadline, lazy=self.lazy)
        if W is None:
            logger.info(
                "%s: no path within %.0f ms (%d configurations checked)",
                self.arm.robot_id,
                1e3 * budget_s,
                check.n_checked,
            )
            return None
        W = self._shortcut(check, W, escape=escape, rng=rng, deadline=deadline)
        return self._result(W, t0)

    def _result(self, W: Array, t0: float) -> JointPath:
        W = np.array(W, dtype=np.float64)
        W.flags.writeable = False
        return JointPath(waypoints=W, length_rad=path_length_rad(W), planning_time_s=planning_clock() - t0)

    # ------------------------------------------------------------------------------------------------------
    # RRT-Connect

    def _add_prefix(
        self, tree: _Tree, parent: int, q_from: Array, samples: Array, reach: int, *, verified: bool
    ) -> int:
        """Add the first ``reach`` samples (k, 6) of an edge from node ``parent`` (at ``q_from``) to ``tree``,
        as nodes about ``extend_step_rad`` apart (denser trees give better nearest neighbours), ending on
        ``samples[reach − 1]``. Returns the last node added (``parent`` when ``reach`` is 0). ``verified``:
        the edge was checked at full resolution (not lazily)."""
        if reach == 0:
            return parent
        spacing = float(np.linalg.norm(samples[-1] - q_from)) / samples.shape[0]  # [rad] between samples
        every = max(1, int(self.extend_step_rad / max(spacing, 1e-12)))
        for k in [*range(every - 1, reach - 1, every), reach - 1]:
            parent = tree.add(samples[k], parent, verified=verified)
        return parent

    def _toward(self, tree: _Tree, target: Array, max_step: float) -> tuple[int, Array]:
        """(nearest node of ``tree`` to ``target``, the point at most ``max_step`` [rad] from it toward it)."""
        i = tree.nearest(target)
        q_near = tree.nodes[i]
        delta = target - q_near
        dist = float(np.linalg.norm(delta))
        return i, (target.copy() if dist <= max_step else q_near + (max_step / dist) * delta)

    def _rrt_connect(
        self,
        check: ConfigurationChecker,
        qs: Array,
        qg: Array,
        *,
        escape: bool,
        rng: np.random.Generator,
        deadline: float,
        lazy: bool,
    ) -> Array | None:
        """Waypoints (m, 6) from qs to qg through the two trees, or None at the deadline.

        One iteration: EXTEND tree ``a`` from its node nearest a random target by at most
        ``extend_step_rad`` to ``q_new``, and CONNECT tree ``b`` greedily from its node nearest ``q_new``
        straight to it. Both edges go into the same batched calls (the connect edge speculatively aims at the
        full extend step; when the extend is cut short a second connect aims at where it stopped). An edge
        from a start inside a margin follows the escape rule, checked on its own.

        ``lazy`` (lazy collision checking): the other edges are measured at every ``coarse_stride``-th sample
        only; when the trees connect, the unverified edges of the path are checked at ``resolution_rad`` (one
        batched call per tree); an edge that fails (an obstacle slipped between two coarse samples) is cut
        from its tree with everything below it, and the search goes on.
        """
        start_tree, goal_tree = _Tree(qs), _Tree(qg)
        lo, hi = self.arm.q_lower, self.arm.q_upper
        a, b = start_tree, goal_tree
        while planning_clock() < deadline:
            target = b.nodes[0].copy() if rng.random() < self.goal_bias else rng.uniform(lo, hi)
            i, q_to = self._toward(a, target, self.extend_step_rad)
            j = b.nearest(q_to)
            a_escape = escape and a is start_tree and i == 0
            b_escape = escape and b is start_tree and j == 0
            q_a, q_b = a.nodes[i].copy(), b.nodes[j].copy()
            if a_escape or b_escape:
                ext = check.edge_prefix(q_a, q_to, escape=a_escape)
                con = check.edge_prefix(q_b, q_to, escape=b_escape) if ext[1] == ext[0].shape[0] else None
                ext_full, con_full = a_escape or not lazy, b_escape or not lazy
            else:
                ext, con = check.edge_prefixes(np.stack([q_a, q_b]), np.stack([q_to, q_to]), lazy=lazy)
                ext_full = con_full = not lazy
            new = self._add_prefix(a, i, q_a, *ext, verified=ext_full)
            if ext[1] == 0:
                a, b = b, a
                continue
            if con is not None:
                other = self._add_prefix(b, j, q_b, *con, verified=con_full)
            if ext[1] < ext[0].shape[0] or con is None:  # extend cut short: connect toward where it stopped
                q_new = a.nodes[new].copy()
                j = b.nearest(q_new)
                q_b = b.nodes[j].copy()
                if escape and b is start_tree and j == 0:
                    con, con_full = check.edge_prefix(q_b, q_new, escape=True), True
                else:
                    con, con_full = check.edge_prefixes(q_b[None], q_new[None], lazy=lazy)[0], not lazy
                other = self._add_prefix(b, j, q_b, *con, verified=con_full)
            if con[1] == con[0].shape[0]:
                i_start, i_goal = (new, other) if a is start_tree else (other, new)
                if self._verify(
                    check, [(start_tree, start_tree.chain(i_start)), (goal_tree, goal_tree.chain(i_goal))]
                ):
                    forward = start_tree.nodes[start_tree.chain(i_start)[::-1]]  # start … connection
                    backward = goal_tree.nodes[goal_tree.chain(i_goal)]  # connection … goal
                    W = np.concatenate([forward, backward[1:]], axis=0)
                    W[0], W[-1] = qs, qg
                    logger.debug(
                        "%s: RRT-Connect joined %d + %d nodes", self.arm.robot_id, start_tree.size, goal_tree.size
                    )
                    return W
            a, b = b, a
        return None

    @staticmethod
    def _verify(check: ConfigurationChecker, chains: list[tuple[_Tree, list[int]]]) -> bool:
        """Check the unverified edges of chains of nodes (leaf … root, one per tree) at full resolution, all in
        the same batched calls; mark them verified, or cut the child of each failing one from its tree.
        True when every edge of every chain is valid."""
        todo = [(tree, k) for tree, chain in chains for k in chain[:-1] if not tree.verified[k]]
        if not todo:
            return True
        ok = check.edges_valid(
            np.stack([tree.nodes[tree.parent[k]] for tree, k in todo]),
            np.stack([tree.nodes[k] for tree, k in todo]),
        )
        for (tree, k), good in zip(todo, ok, strict=True):
            if good:
                tree.verified[k] = True
        for (tree, k), good in zip(todo, ok, strict=True):
            if not good and tree.alive[k]:
                tree.kill(k)
        return bool(ok.all())

    # ------------------------------------------------------------------------------------------------------
    # shortcut smoothing

    def _shortcut(
        self,
        check: ConfigurationChecker,
        W: Array,
        *,
        escape: bool,
        rng: np.random.Generator,
        deadline: float,
    ) -> Array:
        """Shorten waypoints W (m, 6) by random shortcuts (``shortcut_attempts`` in all; stops at the deadline).

        Rounds of ``shortcut_batch`` candidates: each a pair of random points along the current path (a fifth
        of them from the start itself, whose corner is the first to cut), all checked in the same batched
        calls; the valid ones are applied greedily, largest saving first, skipping any that overlaps one
        already applied in the round.
        """
        W = W.copy()
        remaining = self.shortcut_attempts
        while remaining > 0 and W.shape[0] > 2 and planning_clock() < deadline:
            k = min(self.shortcut_batch, remaining)
            remaining -= k
            cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))])
            s = np.sort(rng.uniform(0.0, cum[-1], size=(k, 2)), axis=1)
            s[rng.random(k) < 0.2, 0] = 0.0
            cands: list[_Shortcut] = []
            for s1, s2 in s:
                k1, p1 = _point_at(W, cum, float(s1))
                k2, p2 = _point_at(W, cum, float(s2))
                if k1 != k2:  # on the same segment: already straight
                    saving = float(s2 - s1) - float(np.linalg.norm(p2 - p1))
                    cands.append(_Shortcut(saving, float(s1), float(s2), k1, k2, p1, p2))
            if not cands:
                continue
            ok = np.zeros(len(cands), dtype=bool)
            normal = [i for i, c in enumerate(cands) if not (escape and c.s1 == 0.0)]
            if normal:  # screened (lazy: coarse samples only), the chosen ones are checked in full below
                ok[normal] = check.edges_valid(
                    np.stack([cands[i].p1 for i in normal]),
                    np.stack([cands[i].p2 for i in normal]),
                    lazy=self.lazy,
                )
            for i, c in enumerate(cands):
                if escape and c.s1 == 0.0:  # the guard's escape rule from a start inside a margin
                    samples, reach = check.edge_prefix(c.p1, c.p2, escape=True)
                    ok[i] = reach == samples.shape[0]
            chosen: list[_Shortcut] = []
            for c in sorted((cands[i] for i in np.flatnonzero(ok)), key=lambda c: -c.saving):
                if all(c.s2 <= o.s1 or c.s1 >= o.s2 for o in chosen):
                    chosen.append(c)
            screened = [c for c in chosen if self.lazy and not (escape and c.s1 == 0.0)]
            if screened:
                full = check.edges_valid(np.stack([c.p1 for c in screened]), np.stack([c.p2 for c in screened]))
                failed = {id(c) for c, f in zip(screened, full, strict=True) if not f}
                chosen = [c for c in chosen if id(c) not in failed]
            # apply from the end of the path backward so the earlier segment indices stay right
            for c in sorted(chosen, key=lambda c: -c.s1):
                head = W[: c.k1 + 1] if c.s1 == 0.0 else np.vstack([W[: c.k1 + 1], c.p1])
                W = np.vstack([head, c.p2, W[c.k2 + 1 :]])
        return W
