"""Collision-free joint-space paths for an arm's free moves: the handover's APPROACH leg and idle moves (§G).

The straight joint line from where an arm waits to the IK of its pre-grasp may pass within millimetres of an
obstacle (the pipe of ``config/pipe.yaml``), where the command guard refuses it. :class:`JointPathPlanner`
finds a path whose every configuration is valid (:mod:`robots.planning.configuration_checker`):

1. the straight line, when it is valid (2 waypoints);
2. otherwise RRT-Connect (Kuffner & LaValle, ICRA 2000) in joint space, the joint limits as bounds: two
   trees grown from the start and the goal; each iteration EXTENDs one tree toward a random sample (the
   other tree's root with probability ``goal_bias``) by at most ``extend_step_rad``, then CONNECTs the
   other tree greedily toward the new node; the trees swap roles every iteration. Edges are checked in
   one batched scene call each, and an edge that is blocked part way keeps its valid prefix (greedy
   connect in one call);
3. shortcut smoothing: ``shortcut_attempts`` random pairs of points along the path, each replaced by the
   straight line between them when that line is valid (checked like any edge).

No path within ``max_time_s`` → None. Random numbers come from ``numpy.random.default_rng(seed)`` drawn
anew for each :meth:`JointPathPlanner.plan`, so a call is deterministic (as long as it does not time out).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from robots.errors import InvalidInputError
from robots.planning.configuration_checker import ConfigurationChecker
from robots.planning.joint_path import JointPath, path_length_rad
from robots.planning.path_timing import time_parameterize

if TYPE_CHECKING:
    from robots.collision.collision_scene import CollisionScene
    from robots.kinematics.arm_model import ArmModel

__all__ = ["JointPath", "JointPathPlanner", "time_parameterize"]

Array = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)

OtherArmCapsules = tuple[npt.ArrayLike, npt.ArrayLike]
"""Another arm's capsules: (segments (c, 2, 3) world axes [m], radii (c,) [m])."""


class _Tree:
    """An RRT tree: nodes (n, 6) [rad] and each node's parent index (−1 for the root)."""

    def __init__(self, root: Array, capacity: int = 256) -> None:
        self.nodes = np.empty((capacity, 6))
        self.parent = np.empty(capacity, dtype=np.int64)
        self.nodes[0] = root
        self.parent[0] = -1
        self.size = 1

    def add(self, q: Array, parent: int) -> int:
        if self.size == self.nodes.shape[0]:
            self.nodes = np.concatenate([self.nodes, np.empty_like(self.nodes)])
            self.parent = np.concatenate([self.parent, np.empty_like(self.parent)])
        self.nodes[self.size] = q
        self.parent[self.size] = parent
        self.size += 1
        return self.size - 1

    def nearest(self, q: Array) -> int:
        """Index of the node nearest ``q`` (6,) (Euclidean joint distance)."""
        d2 = np.sum((self.nodes[: self.size] - q) ** 2, axis=1)
        return int(np.argmin(d2))

    def chain(self, i: int) -> Array:
        """(k, 6) nodes from ``i`` back to the root."""
        out = []
        while i >= 0:
            out.append(self.nodes[i])
            i = int(self.parent[i])
        return np.array(out)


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
        shortcut_attempts: int = 30,
        coarse_stride: int = 4,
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
        if coarse_stride < 1:
            raise InvalidInputError("coarse_stride", f"must be ≥ 1, got {coarse_stride}")
        self.coarse_stride = int(coarse_stride)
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

        Raises:
            InvalidInputError: a bad shape, a non-finite value, or a start outside the joint limits.
        """
        t0 = time.perf_counter()
        deadline = t0 + self.max_time_s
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
        W = self._rrt_connect(check, qs, qg, escape=escape, rng=rng, deadline=deadline)
        if W is None:
            logger.info(
                "%s: no path within %.0f ms (%d configurations checked)",
                self.arm.robot_id,
                1e3 * self.max_time_s,
                check.n_checked,
            )
            return None
        W = self._shortcut(check, W, escape=escape, rng=rng, deadline=deadline)
        return self._result(W, t0)

    def _result(self, W: Array, t0: float) -> JointPath:
        W = np.array(W, dtype=np.float64)
        W.flags.writeable = False
        return JointPath(waypoints=W, length_rad=path_length_rad(W), planning_time_s=time.perf_counter() - t0)

    # ------------------------------------------------------------------------------------------------------
    # RRT-Connect

    def _grow(
        self, check: ConfigurationChecker, tree: _Tree, target: Array, *, max_step: float, escape_root: bool
    ) -> tuple[int, bool]:
        """Grow ``tree`` from its node nearest ``target`` toward it (at most ``max_step`` [rad]).

        The edge is checked in one call; its valid prefix is added as nodes spaced about
        ``extend_step_rad`` apart. Returns (index of the last node added or −1, target reached).
        """
        i = tree.nearest(target)
        q_near = tree.nodes[i].copy()
        delta = target - q_near
        dist = float(np.linalg.norm(delta))
        if dist == 0.0:
            return i, True
        q_to = target if dist <= max_step else q_near + (max_step / dist) * delta
        samples, reach = check.edge_prefix(q_near, q_to, escape=escape_root and i == 0)
        if reach == 0:
            return -1, False
        # nodes every ~extend_step_rad along the valid prefix (denser trees give better nearest neighbours)
        spacing = float(np.linalg.norm(q_to - q_near)) / samples.shape[0]  # [rad] between samples
        step_samples = max(1, int(self.extend_step_rad / spacing))
        parent = i
        for k in [*range(step_samples - 1, reach - 1, step_samples), reach - 1]:
            parent = tree.add(samples[k], parent)
        reached = reach == samples.shape[0] and q_to is target
        return parent, reached

    def _rrt_connect(
        self,
        check: ConfigurationChecker,
        qs: Array,
        qg: Array,
        *,
        escape: bool,
        rng: np.random.Generator,
        deadline: float,
    ) -> Array | None:
        """Waypoints (m, 6) from qs to qg through the two trees, or None at the deadline."""
        start_tree, goal_tree = _Tree(qs), _Tree(qg)
        lo, hi = self.arm.q_lower, self.arm.q_upper
        a, b = start_tree, goal_tree
        while time.perf_counter() < deadline:
            target = b.nodes[0] if rng.random() < self.goal_bias else rng.uniform(lo, hi)
            a_escape, b_escape = escape and a is start_tree, escape and b is start_tree
            new, _ = self._grow(check, a, target, max_step=self.extend_step_rad, escape_root=a_escape)
            if new >= 0:
                q_new = a.nodes[new].copy()
                other, reached = self._grow(check, b, q_new, max_step=np.inf, escape_root=b_escape)
                if reached:
                    i_start, i_goal = (new, other) if a is start_tree else (other, new)
                    forward = start_tree.chain(i_start)[::-1]  # start … connection
                    backward = goal_tree.chain(i_goal)  # connection … goal
                    W = np.concatenate([forward, backward[1:]], axis=0)
                    W[0], W[-1] = qs, qg
                    logger.debug(
                        "%s: RRT-Connect joined %d + %d nodes", self.arm.robot_id, start_tree.size, goal_tree.size
                    )
                    return W
            a, b = b, a
        return None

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
        """Shorten waypoints W (m, 6) by ``shortcut_attempts`` random valid shortcuts (stops at the deadline)."""
        W = W.copy()
        for _ in range(self.shortcut_attempts):
            if W.shape[0] <= 2 or time.perf_counter() >= deadline:
                break
            cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))])
            s1, s2 = np.sort(rng.uniform(0.0, cum[-1], size=2))
            # a fifth of the attempts start at the start itself (the corner there is the first to cut)
            if rng.random() < 0.2:
                s1 = 0.0
            k1, p1 = _point_at(W, cum, s1)
            k2, p2 = _point_at(W, cum, s2)
            if k1 == k2:
                continue  # same segment: already straight
            from_start = s1 == 0.0
            samples, reach = check.edge_prefix(p1, p2, escape=escape and from_start)
            if reach < samples.shape[0]:
                continue
            head = W[: k1 + 1] if from_start else np.vstack([W[: k1 + 1], p1])
            W = np.vstack([head, p2, W[k2 + 1 :]])
        return W
