"""A static or moveable obstacle of the cell (§III-D): a coal geometry at a world pose.

Built from the cell config (:mod:`config.schema`: box, cylinder, capsule, sphere, mesh). Capsules and spheres
also keep an analytic form (world axis segment + radius) so that the scene measures them in batched numpy,
without a coal call per link; boxes, cylinders and meshes are measured with ``coal.distance``.

Frames: ``T_world_obstacle`` (4, 4) is the obstacle's local frame in the world; a cylinder's and a capsule's
axis is the local z, centred on the origin; a box is centred on the origin with full extents ``size``.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Literal

import coal
import numpy as np
import numpy.typing as npt

from config.schema import (
    REPO_DIR,
    BoxObstacle,
    CapsuleObstacle,
    CylinderObstacle,
    MeshObstacle,
    Obstacle,
    SphereObstacle,
)
from robots.collision.errors import InvalidPoseError, MeshLoadError
from robots.geometry.se3 import pose_matrix

Array = npt.NDArray[np.float64]
ObstacleKind = Literal["box", "cylinder", "capsule", "sphere", "mesh"]

logger = logging.getLogger(__name__)

_ROTATION_TOL = 1e-6
"""Largest ‖RᵀR − I‖ and |det R − 1| accepted for a pose's rotation."""


_BOTTOM_ROW = np.array([0.0, 0.0, 0.0, 1.0])


def validated_pose(T: npt.ArrayLike, *, what: str) -> Array:
    """``T`` copied as a (4, 4) float array; :class:`InvalidPoseError` if it is not a rigid transform."""
    M = np.array(T, dtype=np.float64)
    if M.shape != (4, 4):
        raise InvalidPoseError(what, f"expected shape (4, 4), got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise InvalidPoseError(what, "contains NaN or inf")
    # np.allclose(M[3], (0, 0, 0, 1), atol=1e-9) written out (the same test, without its overhead)
    if not np.all(np.abs(M[3] - _BOTTOM_ROW) <= 1e-9 + 1e-5 * _BOTTOM_ROW):
        raise InvalidPoseError(what, f"last row must be [0, 0, 0, 1], got {M[3].tolist()}")
    R = M[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > _ROTATION_TOL or abs(np.linalg.det(R) - 1.0) > _ROTATION_TOL:
        raise InvalidPoseError(what, "rotation is not orthonormal and right-handed")
    return M


def validated_poses(T: npt.ArrayLike, *, what: str) -> Array:
    """:func:`validated_pose` for a batch (n, 4, 4) at once (same tolerances), copied as float."""
    M = np.array(T, dtype=np.float64)
    if M.ndim != 3 or M.shape[1:] != (4, 4):
        raise InvalidPoseError(what, f"expected shape (n, 4, 4), got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise InvalidPoseError(what, "contains NaN or inf")
    bottom = np.array([0.0, 0.0, 0.0, 1.0])
    if np.any(np.abs(M[:, 3] - bottom) > 1e-9 + 1e-5 * bottom):  # np.allclose(row, bottom, atol=1e-9)
        raise InvalidPoseError(what, "last row must be [0, 0, 0, 1]")
    R = M[:, :3, :3]
    gram = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(1, 2))
    if np.any(gram > _ROTATION_TOL) or np.any(np.abs(np.linalg.det(R) - 1.0) > _ROTATION_TOL):
        raise InvalidPoseError(what, "rotation is not orthonormal and right-handed")
    return M


def _coal_transform(T_world_obstacle: Array) -> coal.Transform3s:
    return coal.Transform3s(T_world_obstacle[:3, :3].copy(), T_world_obstacle[:3, 3].copy())


class SceneObstacle:
    """One obstacle: its coal geometry, its world pose, and for capsules/spheres the analytic axis.

    A handle: :meth:`set_pose` moves it; the attributes are the current state.
    """

    name: str
    kind: ObstacleKind
    geometry: coal.CollisionGeometry
    """The coal shape (Box, Cylinder, Capsule, Sphere) or BVH mesh, in the obstacle's local frame."""
    transform: coal.Transform3s
    """coal's copy of ``T_world_obstacle`` (kept in sync by :meth:`set_pose`)."""
    radius: float | None
    """Capsule/sphere radius [m]; None for the coal-only kinds."""

    def __init__(
        self,
        name: str,
        kind: ObstacleKind,
        geometry: coal.CollisionGeometry,
        T_world_obstacle: npt.ArrayLike,
        *,
        axis_local: Array | None = None,
        radius: float | None = None,
    ) -> None:
        """axis_local: (2, 3) end points of a capsule's axis in the obstacle frame [m] (a sphere: twice its
        centre); radius [m]. Both given for the analytic kinds, both None otherwise."""
        if (axis_local is None) != (radius is None):
            raise ValueError("axis_local and radius go together")
        self.name = name
        self.kind = kind
        self.geometry = geometry
        self.radius = radius
        self._axis_local = None if axis_local is None else np.asarray(axis_local, dtype=np.float64)
        self._T_world_obstacle = np.eye(4)
        self.transform = coal.Transform3s()
        self._segment_world: Array | None = None
        self.pose_version = 0
        """Counts :meth:`set_pose` calls: a cache of anything computed from the pose compares it."""
        self.set_pose(T_world_obstacle)

    @property
    def analytic(self) -> bool:
        """True for capsules and spheres, measured in numpy from :attr:`segment_world` and :attr:`radius`."""
        return self._axis_local is not None

    @property
    def T_world_obstacle(self) -> Array:
        """(4, 4) current pose in the world (a copy)."""
        return self._T_world_obstacle.copy()

    @property
    def segment_world(self) -> Array | None:
        """(2, 3) world end points of the capsule axis [m] (a sphere: its centre twice); None otherwise."""
        return None if self._segment_world is None else self._segment_world.copy()

    def set_pose(self, T_world_obstacle: npt.ArrayLike) -> None:
        """Move the obstacle to ``T_world_obstacle`` (4, 4). A bad pose raises and leaves it where it was."""
        T = validated_pose(T_world_obstacle, what=f"pose of obstacle {self.name!r}")
        self._T_world_obstacle = T
        self.transform = _coal_transform(T)
        if self._axis_local is not None:
            self._segment_world = self._axis_local @ T[:3, :3].T + T[:3, 3]
        self.pose_version += 1


def _resolve(path: str) -> Path:
    p = Path(path)
    return p if p.is_absolute() else REPO_DIR / p


def load_mesh(name: str, path: str, scale: tuple[float, float, float]) -> coal.BVHModelBase:
    """A coal BVH model from an STL/OBJ/DAE file, scaled per axis; :class:`MeshLoadError` if unreadable."""
    resolved = _resolve(path)
    if not resolved.is_file():
        raise MeshLoadError(name, str(resolved), "no such file")
    try:
        mesh = coal.MeshLoader().load(str(resolved), np.asarray(scale, dtype=np.float64))
    except (ValueError, RuntimeError) as exc:
        raise MeshLoadError(name, str(resolved), str(exc).splitlines()[-1]) from exc
    if mesh.num_tris == 0:
        raise MeshLoadError(name, str(resolved), "the mesh has no triangles")
    logger.info("mesh obstacle %r: %d triangles from %s", name, mesh.num_tris, resolved)
    return mesh


def obstacle_from_config(config: Obstacle) -> SceneObstacle:
    """Build a :class:`SceneObstacle` from one ``CellConfig.obstacles`` entry."""
    T = pose_matrix(config.pose.position, config.pose.orientation)
    if isinstance(config, BoxObstacle):
        return SceneObstacle(config.name, "box", coal.Box(*config.size), T)
    if isinstance(config, CylinderObstacle):
        return SceneObstacle(config.name, "cylinder", coal.Cylinder(config.radius, config.length), T)
    if isinstance(config, CapsuleObstacle):
        half = 0.5 * config.length
        axis = np.array([[0.0, 0.0, -half], [0.0, 0.0, half]])
        return SceneObstacle(
            config.name,
            "capsule",
            coal.Capsule(config.radius, config.length),
            T,
            axis_local=axis,
            radius=config.radius,
        )
    if isinstance(config, SphereObstacle):
        return SceneObstacle(
            config.name,
            "sphere",
            coal.Sphere(config.radius),
            T,
            axis_local=np.zeros((2, 3)),
            radius=config.radius,
        )
    if isinstance(config, MeshObstacle):
        return SceneObstacle(config.name, "mesh", load_mesh(config.name, config.path, config.scale), T)
    raise TypeError(f"unknown obstacle config {type(config).__name__}")
