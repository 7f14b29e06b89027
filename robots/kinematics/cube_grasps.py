"""The six grasps of the cube (one per face, §V of the paper) and their pre-grasp poses.

Grasp ``g`` (face order +x, −x, +y, −y, +z, −z of the object frame) is the pose ``T_object_tool`` of the
gripper's TCP in the object frame:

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

The jaws closed on the cube are ``size`` apart (``ArmModel.capsule_segments(..., jaw_width=size)``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from config.schema import ObjectConfig
from robots.errors import InvalidInputError
from robots.geometry.se3 import pose_inverse

Array = npt.NDArray[np.float64]

FACE_NAMES: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z")
"""Face of each grasp index 0..5, in the object frame."""

FACE_NORMALS_OBJECT: Array = np.array(
    [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
)
"""(6, 3) outward unit normal of each face in the object frame."""
FACE_NORMALS_OBJECT.flags.writeable = False

N_GRASPS = 6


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


def object_grasps(obj: ObjectConfig) -> Array:
    """The cell object's six grasps ``T_object_tool`` (6, 4, 4): every module takes them from here."""
    return cube_grasps(obj.size, obj.grasp_depth)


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
