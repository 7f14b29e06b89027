"""The grasps of the cube (one per face and jaw angle, §V of the paper) and their pre-grasp poses.

The paper grasps each face one way (six grasps). Here a face may also be offered at further jaw angles about
its normal (``object.jaw_angles_deg``, default ``(0,)``: the paper's six; ``object.jaw_angle_faces``: which
faces, default all): grasps 0..5 are always the six faces at 0°, then each further angle on each of those faces
(:func:`grasp_table`). Face ``f`` (order +x, −x, +y, −y, +z, −z of
the object frame) at 0° is the pose ``T_object_tool`` of the gripper's TCP in the object frame:

- the tool origin (TCP, between the jaw tips) is ``grasp_depth`` inside the face, on its centre line
  (``(size/2 − grasp_depth)·n`` from the cube's centre): the jaws cover only the outer part of the cube, so
  two grippers on opposite faces keep ``size − 2·grasp_depth`` between their finger tips during a handover
  (with the TCP at the centre they would meet);
- the tool's z axis points INTO the cube, ``z_tool = −n`` with ``n`` the face's outward normal (the approach
  direction: the gripper comes from outside that face);
- the jaws close along the tool's y axis (:data:`robots.kinematics.parallel_gripper.JAW_CLOSING_AXIS_TOOL`),
  fixed to the next object axis in the cycle x → y → z → x: faces ±x close along object +y, faces ±y along
  object +z, faces ±z along object +x (``y_tool = +e_{(k+1) mod 3}`` for a face normal along axis ``k``);
- ``x_tool = y_tool × z_tool`` (a proper rotation).

At angle ``α`` the tool is turned about its own z (the face normal): ``T_object_tool(f, α) = T_object_tool(f,
0)·Rot_z(α)``, so the jaws close along another axis in the face (at 90°: faces ±x close along object z).

The jaws closed on the cube are ``size`` apart (``ArmModel.capsule_segments(..., jaw_width=size)``).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

from config.schema import ObjectConfig
from robots.errors import InvalidInputError
from robots.geometry.se3 import pose_inverse

Array = npt.NDArray[np.float64]

FACE_NAMES: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z")
"""Name of each face 0..5, in the object frame (grasp ``g`` is on face ``g % 6``)."""

FACE_NORMALS_OBJECT: Array = np.array(
    [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
)
"""(6, 3) outward unit normal of each face in the object frame."""
FACE_NORMALS_OBJECT.flags.writeable = False

N_FACES = 6
"""Faces of the cube."""
N_GRASPS = N_FACES
"""Grasps at 0° (one per face); a cell offers ``n_grasps(obj)``."""


def cube_grasps(size: float, grasp_depth: float | None = None) -> Array:
    """``T_object_tool`` (6, 4, 4) of the six face grasps of a cube of edge ``size`` [m] (see module doc).

    ``grasp_depth`` [m]: how far the jaw tips reach over each face, in (0, size/2]; ``None``: size/2 (the TCP
    at the cube's centre).
    """
    s = float(size)
    if not np.isfinite(s) or s <= 0.0:
        raise InvalidInputError("size", f"cube edge must be positive, got {size}")
    depth = 0.5 * s if grasp_depth is None else float(grasp_depth)
    if not np.isfinite(depth) or depth <= 0.0 or depth > 0.5 * s + 1e-12:
        raise InvalidInputError("grasp_depth", f"must be in (0, size/2 = {0.5 * s}] m, got {grasp_depth}")
    T = np.zeros((N_GRASPS, 4, 4))
    for g, n in enumerate(FACE_NORMALS_OBJECT):
        k = int(np.flatnonzero(n)[0])  # axis of the face normal
        y = np.zeros(3)
        y[(k + 1) % 3] = 1.0  # jaw closing axis, in the face
        z = -n  # approach: into the cube
        x = np.cross(y, z)
        T[g, :3, :3] = np.column_stack([x, y, z])
        T[g, :3, 3] = (0.5 * s - depth) * n  # TCP grasp_depth inside the face
        T[g, 3, 3] = 1.0
    return T


def grasp_table(obj: ObjectConfig) -> tuple[tuple[int, float], ...]:
    """(face 0..5, jaw angle [deg]) of each grasp of ``obj``: the six faces at 0° first (the paper's grasps
    0..5), then for each further angle of ``jaw_angles_deg`` each face of ``jaw_angle_faces`` (all when None),
    in face order."""
    faces = obj.jaw_angle_faces
    extra = range(N_FACES) if faces is None else sorted(FACE_NAMES.index(f) for f in faces)
    table = [(f, 0.0) for f in range(N_FACES)]
    for a in obj.jaw_angles_deg[1:]:
        table.extend((f, float(a)) for f in extra)
    return tuple(table)


def jaw_rotated(T_object_tool: npt.ArrayLike, angle_rad: float) -> Array:
    """A grasp ``T_object_tool`` (4, 4) turned about its own tool z (the face normal) by ``angle_rad``:
    ``T_object_tool·Rot_z(angle)``."""
    Rz = np.eye(4)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    Rz[:2, :2] = [[c, -s], [s, c]]
    return np.asarray(T_object_tool, dtype=np.float64) @ Rz


def object_grasps(obj: ObjectConfig) -> Array:
    """The cell object's grasps ``T_object_tool`` (n, 4, 4), in the order of :func:`grasp_table`: every module
    takes them from here."""
    base = cube_grasps(obj.size, obj.grasp_depth)
    table = grasp_table(obj)
    if len(table) == N_FACES:
        return base
    return np.stack([base[f] if a == 0.0 else jaw_rotated(base[f], np.radians(a)) for f, a in table])


def n_grasps(obj: ObjectConfig) -> int:
    """How many grasps ``object_grasps(obj)`` offers."""
    return len(grasp_table(obj))


def grasp_faces(obj: ObjectConfig) -> tuple[int, ...]:
    """The cube face (0..5: +x, −x, +y, −y, +z, −z) of each of ``object_grasps(obj)``: two arms never hold
    grasps of the same face."""
    return tuple(f for f, _ in grasp_table(obj))


def grasp_name(obj: ObjectConfig, grasp: int) -> str:
    """``"+x"`` for a grasp at 0°, ``"+x@90"`` at another jaw angle [deg]."""
    table = grasp_table(obj)
    if not 0 <= grasp < len(table):
        raise InvalidInputError("grasp", f"must be in [0, {len(table)}), got {grasp}")
    face, angle = table[grasp]
    return FACE_NAMES[face] if angle == 0.0 else f"{FACE_NAMES[face]}@{angle:g}"


def same_face_grasps(obj: ObjectConfig, grasps: Iterable[int]) -> frozenset[int]:
    """Every grasp on a face of one of ``grasps``: what a holder of those grasps makes busy for the others."""
    faces_of = grasp_faces(obj)
    faces = {faces_of[g] for g in grasps}
    return frozenset(g for g, f in enumerate(faces_of) if f in faces)


def T_tool_object(T_object_tool: npt.ArrayLike) -> Array:
    """The object in the tool frame (..., 4, 4) for a grasp ``T_object_tool`` (..., 4, 4) (its inverse)."""
    return pose_inverse(T_object_tool)


def pregrasp_pose(T_world_object: npt.ArrayLike, T_object_tool: npt.ArrayLike, standoff: float) -> Array:
    """``T_world_tool`` (..., 4, 4) of the pre-grasp: the grasp backed off ``standoff`` [m] along −z_tool.

    That is away from the face, along its outward normal:
    ``T_world_tool = T_world_object · T_object_tool · Trans(0, 0, −standoff)``.
    Broadcasts over leading axes of ``T_world_object`` and ``T_object_tool``.
    """
    d = float(standoff)
    if not np.isfinite(d) or d < 0.0:
        raise InvalidInputError("standoff", f"must be ≥ 0, got {standoff}")
    T_wt = np.asarray(T_world_object, dtype=np.float64) @ np.asarray(T_object_tool, dtype=np.float64)
    out = np.array(T_wt, copy=True)
    out[..., :3, 3] -= d * T_wt[..., :3, 2]
    return out
