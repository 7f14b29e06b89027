"""The camera's line of sight to the object: a volume no link may enter (§III-D, the occlusion of Fig. 1).

The volume is a capsule whose axis runs from the camera's optical centre toward the object's centre and stops
``line_of_sight_clearance`` short of it, so the jaws of the arm holding the object do not count as an
occlusion; its radius is ``line_of_sight_radius`` (:class:`config.schema.CameraConfig`). The camera looks
along its local +z (OpenCV convention).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import CameraConfig
from robots.compiled import kernel, register_warm_up
from robots.geometry.se3 import pose_matrix
from robots.kernel_arrays import as_kernel_array

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class LineOfSight:
    """The line-of-sight capsule in the world."""

    segment: Array
    """(2, 3) axis end points [m]: the camera origin, then the point ``clearance`` short of the object."""
    radius: float
    """Capsule radius [m]."""


def line_of_sight_segment(
    p_world_camera: npt.ArrayLike, p_world_object: npt.ArrayLike, *, clearance: float
) -> Array:
    """(2, 3) axis [m] from the camera origin toward the object centre, stopping ``clearance`` [m] short.

    An object closer to the camera than ``clearance`` gives a zero-length axis at the camera (a sphere).
    """
    c = np.asarray(p_world_camera, dtype=np.float64).reshape(3)
    o = np.asarray(p_world_object, dtype=np.float64).reshape(3)
    if clearance < 0.0 or not math.isfinite(clearance):
        raise ValueError(f"clearance must be finite and ≥ 0 [m], got {clearance}")
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(o))):
        raise ValueError("camera and object positions must be finite")
    v = o - c
    length = float(np.linalg.norm(v))
    reach = max(length - clearance, 0.0)  # axis length [m]
    end = c if length == 0.0 else c + v * (reach / length)
    return np.stack([c, end])


def line_of_sight_segments(
    p_world_camera: npt.ArrayLike, p_world_objects: npt.ArrayLike, *, clearance: float
) -> Array:
    """(n, 2, 3) :func:`line_of_sight_segment` for object centres (n, 3) [m] at once."""
    c = np.asarray(p_world_camera, dtype=np.float64).reshape(3)
    o = np.asarray(p_world_objects, dtype=np.float64)
    if o.ndim != 2 or o.shape[1] != 3:
        raise ValueError(f"object positions must be (n, 3), got {o.shape}")
    if clearance < 0.0 or not math.isfinite(clearance):
        raise ValueError(f"clearance must be finite and ≥ 0 [m], got {clearance}")
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(o))):
        raise ValueError("camera and object positions must be finite")
    v = o - c
    length = np.sqrt(np.sum(v * v, axis=1))
    reach = np.maximum(length - clearance, 0.0)  # axis length [m]
    scale = np.where(length > 0.0, reach / np.where(length > 0.0, length, 1.0), 0.0)
    end = c + v * scale[:, None]
    return np.stack([np.broadcast_to(c, end.shape), end], axis=1)


def camera_pose(camera: CameraConfig) -> Array:
    """(4, 4) ``T_world_camera`` of a configured camera."""
    return pose_matrix(camera.pose.position, camera.pose.orientation)


def line_of_sight(camera: CameraConfig, p_world_object: npt.ArrayLike) -> LineOfSight:
    """The line-of-sight capsule of ``camera`` to the object centre ``p_world_object`` (3,) [m]."""
    segment = line_of_sight_segment(camera.pose.position, p_world_object, clearance=camera.line_of_sight_clearance)
    return LineOfSight(segment=segment, radius=camera.line_of_sight_radius)


def in_field_of_view(T_world_camera: npt.ArrayLike, p_world_object: npt.ArrayLike, *, fov_deg: float) -> Array:
    """Whether points (..., 3) [m] lie inside the camera's viewing cone (full angle ``fov_deg`` [deg]).

    A point is inside when the angle between the optical axis (camera +z) and the ray to it is at most
    ``fov_deg / 2`` and it is in front of the camera. Returns a bool array of shape (...).
    """
    T = np.asarray(T_world_camera, dtype=np.float64)
    p = np.asarray(p_world_object, dtype=np.float64)
    if not 0.0 < fov_deg < 180.0:
        raise ValueError(f"fov_deg must be in (0, 180), got {fov_deg}")
    ray = p - T[:3, 3]
    axis = T[:3, 2]  # optical axis (camera +z) in the world
    along = ray @ axis  # ‖ray‖ cos(angle)
    dist = np.linalg.norm(ray, axis=-1)
    # angle ≤ fov/2  ⇔  ray·axis ≥ ‖ray‖ cos(fov/2), and in front (along > 0)
    return np.asarray((along > 0.0) & (along >= dist * math.cos(math.radians(0.5 * fov_deg))))


@kernel
def _pose_rows_segments_kernel(T: Array, p_cam: Array, clearance: float, tol: float, out: Array) -> bool:
    """out (n, 2, 3) = :func:`line_of_sight_segments` of the poses T (n, 4, 4), in the same operation order;
    returns False (out unusable) when some pose is not finite, rigid within ``tol`` or has a bad last row."""
    for i in range(T.shape[0]):
        for a in range(4):
            for b in range(4):
                if not math.isfinite(T[i, a, b]):
                    return False
        for b in range(4):  # the last row, as np.allclose(row, (0, 0, 0, 1), atol=1e-9)
            want = 1.0 if b == 3 else 0.0
            if abs(T[i, 3, b] - want) > 1e-9 + 1e-5 * want:
                return False
        for a in range(3):  # ‖RᵀR − I‖max
            for b in range(3):
                g = T[i, 0, a] * T[i, 0, b] + T[i, 1, a] * T[i, 1, b] + T[i, 2, a] * T[i, 2, b]
                if abs(g - (1.0 if a == b else 0.0)) > tol:
                    return False
        det = (
            T[i, 0, 0] * (T[i, 1, 1] * T[i, 2, 2] - T[i, 1, 2] * T[i, 2, 1])
            - T[i, 0, 1] * (T[i, 1, 0] * T[i, 2, 2] - T[i, 1, 2] * T[i, 2, 0])
            + T[i, 0, 2] * (T[i, 1, 0] * T[i, 2, 1] - T[i, 1, 1] * T[i, 2, 0])
        )
        if abs(det - 1.0) > tol:
            return False
        vx, vy, vz = T[i, 0, 3] - p_cam[0], T[i, 1, 3] - p_cam[1], T[i, 2, 3] - p_cam[2]
        length = math.sqrt(vx * vx + vy * vy + vz * vz)
        reach = max(length - clearance, 0.0)
        scale = reach / length if length > 0.0 else 0.0
        out[i, 0, 0], out[i, 0, 1], out[i, 0, 2] = p_cam[0], p_cam[1], p_cam[2]
        out[i, 1, 0], out[i, 1, 1], out[i, 1, 2] = (
            p_cam[0] + vx * scale,
            p_cam[1] + vy * scale,
            p_cam[2] + vz * scale,
        )
    return True


def pose_rows_line_of_sight(
    p_world_camera: Array, T_world_objects: Array, *, clearance: float, rotation_tol: float
) -> Array | None:
    """(n, 2, 3) :func:`line_of_sight_segments` of object poses (n, 4, 4) [m], or None when some pose is not
    a rigid transform (not finite, last row not (0, 0, 0, 1) within 1e-9, ‖RᵀR − I‖ or |det R − 1| above
    ``rotation_tol``): the caller then raises its validation error. One compiled pass (the selection cycle's
    scene query gets one pose per configuration). ``p_world_camera`` (3,) [m], clearance [m] ≥ 0."""
    T = as_kernel_array(T_world_objects)
    out = np.empty((T.shape[0], 2, 3))
    ok = _pose_rows_segments_kernel(T, as_kernel_array(p_world_camera), float(clearance), float(rotation_tol), out)
    return out if ok else None


def _warm_up() -> None:
    pose_rows_line_of_sight(np.zeros(3), np.eye(4)[None], clearance=0.07, rotation_tol=1e-6)


register_warm_up(_warm_up)
