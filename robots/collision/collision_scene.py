"""The collision scene of a cell: minimum distance from every link of an arm to every obstacle (§III-D).

Obstacles are the static scene (config ``obstacles``, moveable with :meth:`CollisionScene.set_obstacle_pose`),
the other robots' links (capsules, given per call) and the camera's line of sight to the object (a capsule no
link may enter, :mod:`robots.collision.line_of_sight`). For each configuration and each link capsule the scene
returns the distance to the nearest of them, both witness points and the nearest one's name: the inputs of
``d_act,j`` / ``d_next,j`` of the collision risk (Eqs. (9)–(10)).

How it is computed, for speed (a cycle needs ~24 configurations × ~10 capsules):
- capsule and sphere obstacles, the other arms and the line of sight: one batched numpy call
  (:func:`robots.collision.segment_distance.capsule_distances`) over every (configuration, link, obstacle);
- boxes, cylinders and meshes: ``coal`` (``ComputeDistance`` functors built once per link × obstacle, one
  request/result/transform reused, witness points read only when a distance beats the current nearest);
  a compiled pass (:mod:`robots.collision.coal_bounds`) first applies the boxes' exact end-point distances
  and culls every pair whose lower bound cannot beat the link's nearest, so a cycle makes a few coal calls;
- one object pose per configuration: checked and turned into line-of-sight axes in one compiled pass
  (:func:`robots.collision.line_of_sight.pose_rows_line_of_sight`).

Distances are signed: negative is a penetration depth (exact for coal's convex shapes, axis distance minus
radii for capsules). A mesh is a triangle soup: a link entirely inside a closed mesh reads as positive.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import coal
import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.collision.coal_bounds import coal_candidates
from robots.collision.errors import ShapeMismatchError, UnknownObstacleError
from robots.collision.line_of_sight import (
    camera_pose,
    in_field_of_view,
    line_of_sight_segment,
    line_of_sight_segments,
    pose_rows_line_of_sight,
)
from robots.collision.obstacle import (
    _ROTATION_TOL,
    SceneObstacle,
    obstacle_from_config,
    validated_pose,
    validated_poses,
)
from robots.collision.segment_distance import ClosestPoints, capsule_distances

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

logger = logging.getLogger(__name__)

OtherArm = tuple[npt.ArrayLike, npt.ArrayLike]
"""Another arm's capsules: (segments (c2, 2, 3) or (n, c2, 2, 3) world axes [m], radii (c2,) [m])."""

_CUTOFF_SLACK_M = 1e-6
"""Pairs whose lower bound is within this of a query's cutoff are still measured (rounding, coal's tolerance)."""

LINE_OF_SIGHT_SUFFIX = ":line_of_sight"
"""The line of sight's name in :attr:`LinkDistances.nearest` is the camera's name plus this suffix."""


class CapsuleArm(Protocol):
    """What the scene needs of an arm model (``robots.kinematics.ArmModel`` satisfies it)."""

    @property
    def capsule_radii(self) -> npt.NDArray[np.float64]: ...

    def capsule_segments(self, Q: npt.ArrayLike) -> npt.NDArray[np.float64]: ...


@dataclass(frozen=True)
class LinkDistances:
    """Per configuration and per link capsule: the nearest obstacle, its distance and the witness points."""

    distance: Array
    """(n, c) signed distance [m] from each link capsule's surface to the nearest obstacle (inf: none)."""
    point_on_link: Array
    """(n, c, 3) witness point on the link capsule [m] (world)."""
    point_on_obstacle: Array
    """(n, c, 3) witness point on the nearest obstacle [m] (world)."""
    nearest_index: IntArray
    """(n, c) index into :attr:`sources` of the nearest obstacle (−1: none)."""
    sources: tuple[str, ...]
    """Names of everything measured: static obstacles, the line of sight, the other arms (their keys)."""

    @property
    def nearest(self) -> npt.NDArray[np.str_]:
        """(n, c) name of the nearest obstacle of each link ("" where there is none)."""
        names = np.array([*self.sources, ""], dtype=np.str_)
        return names[self.nearest_index]

    @property
    def min_distance(self) -> Array:
        """(n,) smallest distance over the links [m]."""
        return self.distance.min(axis=1) if self.distance.shape[1] else np.full(self.distance.shape[0], np.inf)


@dataclass(frozen=True)
class _StaticConstants:
    """What every query computes from the static obstacles' poses (rebuilt when one moves)."""

    versions: tuple[int, ...]
    """``pose_version`` of every obstacle these were computed at."""
    analytic_segments: Array
    """(A, 2, 3) world axes of the capsule/sphere obstacles [m]."""
    analytic_radii: Array
    """(A,) their radii [m]."""
    analytic_sources: IntArray
    """(A,) their indices into the static names."""
    T_all: Array
    """(K, 4, 4) poses of the coal obstacles (C-contiguous, for the kernel)."""
    box_min: Array
    """(K, 3) local bounding box minimum corners of the coal obstacles [m]."""
    box_max: Array
    """(K, 3) maximum corners [m]."""
    is_box: npt.NDArray[np.bool_]
    """(K,) which coal obstacles are boxes."""
    coal_sources: IntArray
    """(K,) index into the static names of each coal obstacle."""
    coal_world_boxes: Array
    """(K, 2, 3) world axis-aligned boxes (min, max corners) around the coal obstacles [m]."""


def _world_box(T_world_local: Array, local_min: Array, local_max: Array) -> Array:
    """(2, 3) world axis-aligned box (min, max corners) around a local box (min (3,), max (3,)) at a pose."""
    corners = np.array(
        [[(local_min, local_max)[(k >> a) & 1][a] for a in range(3)] for k in range(8)], dtype=np.float64
    )
    world = corners @ T_world_local[:3, :3].T + T_world_local[:3, 3]
    return np.stack([world.min(axis=0), world.max(axis=0)])


def _capsule_boxes(S: Array, r: Array) -> tuple[Array, Array]:
    """(min, max) corners (..., 3) of the axis-aligned boxes around capsules S (..., 2, 3), radii r (...)."""
    return S.min(axis=-2) - r[..., None], S.max(axis=-2) + r[..., None]


def _box_gaps(lo_a: Array, hi_a: Array, lo_b: Array, hi_b: Array) -> Array:
    """(...) distance between axis-aligned boxes (min/max corners (..., 3), broadcast), 0 where they overlap:
    a lower bound of the distance between anything inside them [m]."""
    gap = np.maximum(np.maximum(lo_b - hi_a, lo_a - hi_b), 0.0)
    return np.asarray(np.sqrt((gap * gap).sum(axis=-1)), dtype=np.float64)


def _midpoint_bound(A: Array, B: Array) -> Array:
    """(...) distance from the midpoint of each axis A (..., 2, 3) to the segment B (..., 2, 3), minus half
    A's length [m]: a lower bound of the A–B axis distance (broadcast)."""
    m = 0.5 * (A[..., 0, :] + A[..., 1, :])
    h = 0.5 * np.sqrt(((A[..., 1, :] - A[..., 0, :]) ** 2).sum(axis=-1))
    d = B[..., 1, :] - B[..., 0, :]
    dd = (d * d).sum(axis=-1)
    t = np.clip(((m - B[..., 0, :]) * d).sum(axis=-1) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
    foot = B[..., 0, :] + t[..., None] * d
    return np.asarray(np.sqrt(((m - foot) ** 2).sum(axis=-1)) - h, dtype=np.float64)


def _local_bounds(geometry: coal.CollisionGeometry) -> tuple[Array, Array]:
    """(min (3,), max (3,)) corners of a coal geometry's bounding box in its own frame [m]."""
    geometry.computeLocalAABB()
    box = geometry.aabb_local
    return np.array(box.min_, dtype=np.float64), np.array(box.max_, dtype=np.float64)


class CollisionScene:
    """The obstacles of a cell and the batched distance queries of §III-D."""

    def __init__(self, cell: CellConfig) -> None:
        self._obstacles: dict[str, SceneObstacle] = {}
        for cfg in cell.obstacles:
            self._obstacles[cfg.name] = obstacle_from_config(cfg)
        self._camera = cell.camera
        self._T_world_camera = None if cell.camera is None else camera_pose(cell.camera)
        self._analytic = [o for o in self._obstacles.values() if o.analytic]
        self._coal = [o for o in self._obstacles.values() if not o.analytic]
        self._local_bounds = [_local_bounds(o.geometry) for o in self._coal]
        self._static_names = tuple(self._obstacles)
        # coal query objects, reused across calls; link capsules are created per link index on demand
        self._request = coal.DistanceRequest()
        self._request.enable_signed_distance = True
        self._result = coal.DistanceResult()
        self._link_tf = coal.Transform3s()
        self._link_capsules: list[coal.Capsule] = []
        self._functors: list[list[coal.ComputeDistance]] = []
        self._static_cache: _StaticConstants | None = None
        self._cull = True  # skip coal pairs whose lower bound cannot beat a link's nearest (False: tests)
        self._los_cache: tuple[bytes, Array] | None = None
        logger.info(
            "collision scene: %d analytic and %d coal obstacles, camera %s",
            len(self._analytic),
            len(self._coal),
            None if cell.camera is None else cell.camera.name,
        )

    # ------------------------------------------------------------------------------------------------------
    # The scene

    @property
    def obstacles(self) -> tuple[SceneObstacle, ...]:
        """The static/moveable obstacles, in config order."""
        return tuple(self._obstacles.values())

    def obstacle(self, name: str) -> SceneObstacle:
        try:
            return self._obstacles[name]
        except KeyError:
            raise UnknownObstacleError(name, self._static_names) from None

    def set_obstacle_pose(self, name: str, T_world_obstacle: npt.ArrayLike) -> None:
        """Move obstacle ``name`` to ``T_world_obstacle`` (4, 4). Bad name or pose: raises, no change."""
        self.obstacle(name).set_pose(T_world_obstacle)

    @property
    def line_of_sight_name(self) -> str | None:
        """Name the line of sight has in :attr:`LinkDistances.nearest`, None without a camera."""
        return None if self._camera is None else self._camera.name + LINE_OF_SIGHT_SUFFIX

    def line_of_sight_segments(self, T_world_object: npt.ArrayLike) -> Array:
        """(2, 3), or (n, 2, 3) for object poses (n, 4, 4): the line-of-sight capsule axes [m]."""
        if self._camera is None:
            raise ValueError("the cell has no camera")
        T = np.asarray(T_world_object, dtype=np.float64)
        p_cam = self._camera.pose.position
        clearance = self._camera.line_of_sight_clearance
        if T.shape == (4, 4):
            return line_of_sight_segment(p_cam, T[:3, 3], clearance=clearance)
        return line_of_sight_segments(p_cam, T[:, :3, 3], clearance=clearance)

    def object_in_view(self, T_world_object: npt.ArrayLike) -> bool:
        """Whether the object's centre is inside the camera's field of view (False without a camera)."""
        if self._camera is None or self._T_world_camera is None:
            return False
        T = validated_pose(T_world_object, what="T_world_object")
        return bool(in_field_of_view(self._T_world_camera, T[:3, 3], fov_deg=self._camera.fov_deg))

    # ------------------------------------------------------------------------------------------------------
    # Queries

    def link_distances(
        self,
        segments: npt.ArrayLike,
        radii: npt.ArrayLike,
        *,
        T_world_object: npt.ArrayLike | None = None,
        others: Mapping[str, OtherArm] | Sequence[OtherArm] = (),
        include_line_of_sight: bool = True,
        exclude_links_from_los: Sequence[int] = (),
        exclude_links_from_los_rows: npt.ArrayLike | None = None,
        exclude_others: Mapping[str, npt.ArrayLike] | None = None,
        cutoff: float = np.inf,
    ) -> LinkDistances:
        """Distance from every link capsule of every configuration to the nearest obstacle.

        segments: (n, c, 2, 3) world end points of the link capsules' axes [m] (``capsule_segments(Q)``);
        radii: (c,) their radii [m]. T_world_object: (4, 4) or (n, 4, 4) object pose, needed for the line of
        sight when the cell has a camera (pass ``include_line_of_sight=False`` to leave it out). others: the
        other arms' capsules, by robot id (a sequence is named ``other_0``, ``other_1``...).
        exclude_links_from_los: link indices (the holding gripper's fingers) not measured against the line of
        sight; exclude_links_from_los_rows: (n,) bool, the configurations that exclusion applies to (None: all;
        closed-jaw and open-jaw configurations in one call). exclude_others: by other arm's key, a (n,) bool
        mask of the configurations NOT measured against that arm (several arms' configurations in one call,
        each arm's own masked: the same numbers as one call per arm with the others only). Bad shapes raise
        :class:`ShapeMismatchError`.

        cutoff [m]: only distances below it are wanted (a guard asks "is anything inside my margin?"). Every
        entry below ``cutoff`` is exact, with the same nearest obstacle and witness points as without it;
        an entry at or above it only says so (its value is ≥ ``cutoff``, possibly inf with no nearest):
        pairs whose cheap lower bound (bounding spheres of capsule axes, the coal obstacles' boxes) is at
        least ``cutoff`` are not measured.
        """
        S, r = self._check_links(segments, radii)
        n, c = S.shape[:2]
        groups_seg: list[Array] = []  # each (n, m, 2, 3)
        groups_rad: list[Array] = []  # each (m,)
        groups_src: list[IntArray] = []  # each (m,) index into sources
        sources: list[str] = list(self._static_names)
        static = self._static_constants()

        if self._analytic:
            seg = static.analytic_segments
            groups_seg.append(np.broadcast_to(seg, (n, *seg.shape)))
            groups_rad.append(static.analytic_radii)
            groups_src.append(static.analytic_sources)

        los_column = -1
        if include_line_of_sight and self._camera is not None:
            if T_world_object is None:
                raise ValueError(
                    "the cell has a camera: pass T_world_object for its line of sight "
                    "(or include_line_of_sight=False to leave it out)"
                )
            los = self._los_for(T_world_object, n)
            los_column = sum(g.shape[1] for g in groups_seg)
            groups_seg.append(los[:, None])
            groups_rad.append(np.array([self._camera.line_of_sight_radius]))
            groups_src.append(np.array([len(sources)], dtype=np.int64))
            sources.append(self._camera.name + LINE_OF_SIGHT_SUFFIX)

        other_columns: dict[str, tuple[int, int]] = {}
        for name, (o_seg, o_rad) in self._named_others(others):
            seg_o, rad_o = self._check_other(name, o_seg, o_rad, n)
            first = sum(g.shape[1] for g in groups_seg)
            other_columns[name] = (first, first + rad_o.shape[0])
            groups_seg.append(seg_o)
            groups_rad.append(rad_o)
            groups_src.append(np.full(rad_o.shape[0], len(sources), dtype=np.int64))
            sources.append(name)

        best_d = np.full((n, c), np.inf)
        best_link = np.zeros((n, c, 3))
        best_obst = np.zeros((n, c, 3))
        best_idx = np.full((n, c), -1, dtype=np.int64)

        if groups_seg:
            G = np.concatenate(groups_seg, axis=1)  # (n, M, 2, 3)
            R = np.concatenate(groups_rad)  # (M,)
            src = np.concatenate(groups_src)  # (M,)
            ignored: npt.NDArray[np.bool_] | None = None  # pairs excluded below anyway: no reason to measure
            if np.isfinite(cutoff) and los_column >= 0 and len(exclude_links_from_los):
                ignored = np.zeros((n, c, G.shape[1]), dtype=bool)
                excl_links = self._check_link_indices(exclude_links_from_los, c)
                if exclude_links_from_los_rows is None:
                    ignored[:, excl_links, los_column] = True
                else:
                    rows_ex = np.asarray(exclude_links_from_los_rows, dtype=bool)
                    if rows_ex.shape == (n,):  # a bad shape raises below
                        ignored[np.flatnonzero(rows_ex)[:, None], excl_links[None, :], los_column] = True
            cp = self._capsule_pass(S, r, G, R, cutoff, ignored)  # (n, c, M); None: nothing near enough
            d = np.full((n, c, G.shape[1]), np.inf) if cp is None else cp.distance
            if los_column >= 0 and len(exclude_links_from_los):
                excl = self._check_link_indices(exclude_links_from_los, c)
                d = d.copy()
                if exclude_links_from_los_rows is None:
                    d[:, excl, los_column] = np.inf
                else:
                    los_rows = np.asarray(exclude_links_from_los_rows, dtype=bool)
                    if los_rows.shape != (n,):
                        raise ShapeMismatchError("exclude_links_from_los_rows", f"({n},)", los_rows.shape)
                    d[np.flatnonzero(los_rows)[:, None], excl[None, :], los_column] = np.inf
            if exclude_others:
                d = d.copy() if cp is not None and d is cp.distance else d
                for name, mask in exclude_others.items():
                    if name not in other_columns:
                        raise ValueError(f"exclude_others names {name!r}, not one of the others")
                    rows = np.asarray(mask, dtype=bool)
                    if rows.shape != (n,):
                        raise ShapeMismatchError(f"exclude_others[{name!r}]", f"({n},)", rows.shape)
                    lo, hi = other_columns[name]
                    d[rows, :, lo:hi] = np.inf
            if cp is not None:  # (else every entry stays inf with no nearest, as the all-inf argmin gives)
                k = np.argmin(d, axis=2)  # (n, c)
                ii, jj = np.indices((n, c))
                best_d = d[ii, jj, k]
                best_link = cp.point_a[ii, jj, k]
                best_obst = cp.point_b[ii, jj, k]
                best_idx = np.where(np.isfinite(best_d), src[k], -1)

        if self._coal:
            self._coal_pass(S, r, best_d, best_link, best_obst, best_idx, static, cutoff)

        return LinkDistances(
            distance=best_d,
            point_on_link=best_link,
            point_on_obstacle=best_obst,
            nearest_index=best_idx,
            sources=tuple(sources),
        )

    def arm_link_distances(self, arm: CapsuleArm, Q: npt.ArrayLike, **options: object) -> LinkDistances:
        """:meth:`link_distances` of an arm model at configurations Q (n, 6) [rad] (same keyword options)."""
        return self.link_distances(arm.capsule_segments(Q), arm.capsule_radii, **options)  # type: ignore[arg-type]

    def min_distance(self, segments: npt.ArrayLike, radii: npt.ArrayLike, **options: object) -> Array:
        """(n,) smallest link–obstacle distance per configuration [m] (options of :meth:`link_distances`)."""
        return self.link_distances(segments, radii, **options).min_distance  # type: ignore[arg-type]

    def in_collision(
        self, segments: npt.ArrayLike, radii: npt.ArrayLike, *, margin: float = 0.0, **options: object
    ) -> npt.NDArray[np.bool_]:
        """(n,) True where some link is closer than ``margin`` [m] to an obstacle (``margin`` 0: touching)."""
        if not np.isfinite(margin) or margin < 0.0:
            raise ValueError(f"margin must be finite and ≥ 0 [m], got {margin}")
        return np.asarray(self.min_distance(segments, radii, **options) < margin)

    # ------------------------------------------------------------------------------------------------------
    # Internals

    @staticmethod
    def _check_links(segments: npt.ArrayLike, radii: npt.ArrayLike) -> tuple[Array, Array]:
        S = np.asarray(segments, dtype=np.float64)
        r = np.asarray(radii, dtype=np.float64)
        if S.ndim != 4 or S.shape[2:] != (2, 3):
            raise ShapeMismatchError("segments", "(n, c, 2, 3)", S.shape)
        if r.shape != (S.shape[1],):
            raise ShapeMismatchError("radii", f"({S.shape[1]},)", r.shape)
        if not (np.all(np.isfinite(S)) and np.all(np.isfinite(r))) or np.any(r < 0.0):
            raise ValueError("link segments must be finite and radii finite and ≥ 0")
        return S, r

    @staticmethod
    def _check_other(name: str, segments: npt.ArrayLike, radii: npt.ArrayLike, n: int) -> tuple[Array, Array]:
        S = np.asarray(segments, dtype=np.float64)
        r = np.asarray(radii, dtype=np.float64)
        if S.ndim == 3:
            S = S[None]
        if S.ndim != 4 or S.shape[2:] != (2, 3) or S.shape[0] not in (1, n):
            raise ShapeMismatchError(f"segments of {name!r}", f"(c2, 2, 3) or ({n}, c2, 2, 3)", S.shape)
        if r.shape != (S.shape[1],):
            raise ShapeMismatchError(f"radii of {name!r}", f"({S.shape[1]},)", r.shape)
        if not (np.all(np.isfinite(S)) and np.all(np.isfinite(r))) or np.any(r < 0.0):
            raise ValueError(f"capsules of {name!r} must be finite, radii ≥ 0")
        return np.broadcast_to(S, (n, *S.shape[1:])), r

    @staticmethod
    def _check_link_indices(indices: Sequence[int], c: int) -> IntArray:
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        if np.any((idx < 0) | (idx >= c)):
            raise ValueError(f"exclude_links_from_los {idx.tolist()} out of range for {c} link capsules")
        return idx

    @staticmethod
    def _named_others(others: Mapping[str, OtherArm] | Sequence[OtherArm]) -> list[tuple[str, OtherArm]]:
        if isinstance(others, Mapping):
            return [(str(k), v) for k, v in others.items()]
        return [(f"other_{i}", v) for i, v in enumerate(others)]

    def _static_constants(self) -> _StaticConstants:
        """The per-obstacle arrays every query uses, rebuilt only after an obstacle moved."""
        versions = tuple(o.pose_version for o in self._obstacles.values())
        cached = self._static_cache
        if cached is not None and cached.versions == versions:
            return cached
        names = self._static_names
        analytic = [o.segment_world for o in self._analytic]
        T_all = np.stack([o.T_world_obstacle for o in self._coal]) if self._coal else np.zeros((0, 4, 4))
        box_min = np.array([b[0] for b in self._local_bounds], dtype=np.float64).reshape(-1, 3)
        box_max = np.array([b[1] for b in self._local_bounds], dtype=np.float64).reshape(-1, 3)
        cached = _StaticConstants(
            versions=versions,
            analytic_segments=np.stack([a for a in analytic if a is not None])
            if analytic
            else np.zeros((0, 2, 3)),
            analytic_radii=np.array([o.radius for o in self._analytic], dtype=np.float64),
            analytic_sources=np.array([names.index(o.name) for o in self._analytic], dtype=np.int64),
            T_all=np.ascontiguousarray(T_all),
            box_min=box_min,
            box_max=box_max,
            is_box=np.array([o.kind == "box" for o in self._coal], dtype=bool),
            coal_sources=np.array([names.index(o.name) for o in self._coal], dtype=np.int64),
            coal_world_boxes=np.stack([_world_box(T, *b) for T, b in zip(T_all, self._local_bounds, strict=True)])
            if self._coal
            else np.zeros((0, 2, 3)),
        )
        self._static_cache = cached
        return cached

    def _capsule_pass(
        self, S: Array, r: Array, G: Array, R: Array, cutoff: float, ignored: npt.NDArray[np.bool_] | None = None
    ) -> ClosestPoints | None:
        """:func:`capsule_distances` of every (configuration, link, capsule obstacle) pair, (n, c, M). With a
        finite ``cutoff``, when no pair (but the ``ignored`` ones, (n, c, M) bool) can come closer than it,
        none is measured (None: all inf); otherwise all are (a subset's batch would differ in the last bit
        from the full one)."""
        if np.isfinite(cutoff):
            lo_s, hi_s = _capsule_boxes(S, r)  # (n, c, 3)
            lo_g, hi_g = _capsule_boxes(G, R)  # (n, M, 3)
            near = _box_gaps(lo_s[:, :, None], hi_s[:, :, None], lo_g[:, None], hi_g[:, None]) < (
                cutoff + _CUTOFF_SLACK_M
            )
            if ignored is not None:
                near &= ~ignored
            if near.any():
                # a tighter lower bound of each axis–axis distance: every point of an axis lies within its half
                # length h of its midpoint m, so dist(A, B) ≥ dist(m_a, B) − h_a (and the other way round)
                gap = np.maximum(
                    _midpoint_bound(S[:, :, None], G[:, None]), _midpoint_bound(G[:, None], S[:, :, None])
                )
                near &= gap - r[None, :, None] - R[None, None, :] < cutoff + _CUTOFF_SLACK_M
            if not near.any():
                return None
        return capsule_distances(S[:, :, None], r[None, :, None], G[:, None], R[None, None, :])

    def _los_for(self, T_world_object: npt.ArrayLike, n: int) -> Array:
        """(n, 2, 3) line-of-sight axes for one object pose (4, 4) or one per configuration (n, 4, 4)."""
        T = np.asarray(T_world_object, dtype=np.float64)
        if T.shape == (4, 4):
            key = T.tobytes()
            cached = self._los_cache  # read once: the in-thread selection may query the scene meanwhile
            if cached is None or cached[0] != key:  # a tick asks for one pose many times
                validated_pose(T, what="T_world_object")
                segment = self.line_of_sight_segments(T)
                segment.flags.writeable = False
                cached = (key, segment)
                self._los_cache = cached
            return np.broadcast_to(cached[1], (n, 2, 3))
        if T.shape != (n, 4, 4):
            raise ShapeMismatchError("T_world_object", f"(4, 4) or ({n}, 4, 4)", T.shape)
        assert self._camera is not None
        los = pose_rows_line_of_sight(
            np.asarray(self._camera.pose.position, dtype=np.float64),
            T,
            clearance=self._camera.line_of_sight_clearance,
            rotation_tol=_ROTATION_TOL,
        )
        if los is None:  # some pose is not rigid: the validation's own error (its checks, in numpy)
            validated_poses(T, what="T_world_object")
            return self.line_of_sight_segments(T)  # (the kernel's det rounding at the tolerance's very edge)
        return los

    def _functors_for(self, c: int) -> list[list[coal.ComputeDistance]]:
        """One coal capsule per link index and one ``ComputeDistance`` per (link, coal obstacle), cached."""
        while len(self._link_capsules) < c:
            cap = coal.Capsule(0.0, 0.0)
            self._link_capsules.append(cap)
            self._functors.append([coal.ComputeDistance(cap, o.geometry) for o in self._coal])
        return self._functors

    def _coal_pass(
        self,
        S: Array,
        r: Array,
        best_d: Array,
        best_link: Array,
        best_obst: Array,
        best_idx: IntArray,
        static: _StaticConstants,
        cutoff: float = np.inf,
    ) -> None:
        """Measure the coal obstacles and update the nearest (in place) where one is closer.

        :func:`robots.collision.coal_bounds.coal_candidates` applies the boxes' exact end-point distances and
        lists the pairs whose lower bound can still beat the link's nearest (each link's nearest bound first);
        coal measures those, skipping a pair whose bound a measurement just beat. Ties keep the obstacle
        order (analytic first, then the coal obstacles in config order), as measuring every pair would.
        Pairs whose bound reaches ``cutoff`` are not measured by coal either (see :meth:`link_distances`).
        ``self._cull = False`` measures every pair that is not an exact box (the tests' reference).
        """
        n, c = S.shape[:2]
        if np.isfinite(cutoff):
            # nothing of a capsule's box closer than the cutoff to any obstacle's box: nothing to measure
            lo, hi = _capsule_boxes(S, r)  # (n, c, 3)
            W = static.coal_world_boxes  # (K, 2, 3)
            gaps = _box_gaps(lo[None], hi[None], W[:, None, None, 0], W[:, None, None, 1])  # (K, n, c)
            if not np.any(gaps < cutoff + _CUTOFF_SLACK_M):
                return
        best_k = np.full((n, c), -1, dtype=np.int64)  # the coal obstacle of each nearest (−1: not coal)
        cull = self._cull
        cand = coal_candidates(
            S,
            r,
            static.T_all,
            static.box_min,
            static.box_max,
            static.is_box,
            static.coal_sources,
            best_d,
            best_link,
            best_obst,
            best_idx,
            best_k,
            cutoff=cutoff + _CUTOFF_SLACK_M,
            cull=cull,
        )
        if not cand.count:
            return
        functors = self._functors_for(c)
        caps = self._link_capsules
        tfs = [o.transform for o in self._coal]
        sources = static.coal_sources.tolist()
        req, res, tf = self._request, self._result, self._link_tf
        N = cand.count
        for row, k, bound, half, rot, centre in zip(
            cand.row[:N].tolist(),
            cand.obstacle[:N].tolist(),
            cand.lower_bound[:N].tolist(),
            cand.half_length[:N].tolist(),
            cand.rotation[:N],
            cand.centre[:N],
            strict=True,
        ):
            i, j = divmod(row, c)
            current = float(best_d[i, j])
            if cull and bound > current:  # a pair measured just before beat this bound: no change possible
                continue
            cap = caps[j]
            cap.radius = float(r[j])
            cap.halfLength = half
            tf.setRotation(rot)
            tf.setTranslation(centre)
            res.clear()
            d = functors[j][k](tf, tfs[k], req, res)
            if d < current or (d == current and best_k[i, j] > k):
                best_d[i, j] = d
                best_link[i, j] = res.getNearestPoint1()
                best_obst[i, j] = res.getNearestPoint2()
                best_idx[i, j] = sources[k]
                best_k[i, j] = k
