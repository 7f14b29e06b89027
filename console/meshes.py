"""Triangle meshes the viewer draws itself (viser has no capsule primitive): capsule, cylinder, cone.

Every mesh is built once, in its own local frame with its axis along local +z, centred on the origin; the
scene then only moves it (``segment_pose`` turns a capsule's world axis segment into that pose).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.geometry.se3 import matrix_to_quat

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TriangleMesh:
    """An indexed triangle mesh."""

    vertices: npt.NDArray[np.float32]
    """(n_v, 3) vertex positions in the mesh's local frame [m]."""
    faces: npt.NDArray[np.uint32]
    """(n_f, 3) vertex indices, counter-clockwise seen from outside."""


def _lathe(profile_rz: Array, segments: int) -> TriangleMesh:
    """Revolve a profile (n, 2) of (radius [m], z [m]) points about local z into a closed surface.

    The first and last profile points must lie on the axis (radius 0): they become single pole vertices.
    """
    if profile_rz[0, 0] != 0.0 or profile_rz[-1, 0] != 0.0:
        raise ValueError("a lathe profile must start and end on the axis")
    ring = profile_rz[1:-1]
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    # ring vertices: (n_ring, segments, 3), then the two poles
    verts = np.stack(
        [
            ring[:, :1] * np.cos(phi)[None, :],
            ring[:, :1] * np.sin(phi)[None, :],
            np.broadcast_to(ring[:, 1:2], (len(ring), segments)),
        ],
        axis=-1,
    ).reshape(-1, 3)
    bottom = len(verts)
    top = bottom + 1
    verts = np.vstack([verts, [[0.0, 0.0, profile_rz[0, 1]]], [[0.0, 0.0, profile_rz[-1, 1]]]])
    faces: list[tuple[int, int, int]] = []
    n_ring = len(ring)
    for j in range(segments):
        j1 = (j + 1) % segments
        faces.append((bottom, j1, j))  # bottom cap fan, normal toward −z
        for i in range(n_ring - 1):
            a, b = i * segments + j, i * segments + j1
            c, d = (i + 1) * segments + j, (i + 1) * segments + j1
            faces.append((a, b, d))
            faces.append((a, d, c))
        last = (n_ring - 1) * segments
        faces.append((last + j, last + j1, top))  # top fan, normal toward +z
    return TriangleMesh(verts.astype(np.float32), np.asarray(faces, dtype=np.uint32))


def capsule_mesh(radius: float, half_length: float, *, segments: int = 20, cap_rings: int = 6) -> TriangleMesh:
    """A capsule: a cylinder 2·half_length [m] long on local z, two hemispheres of ``radius`` [m]."""
    if radius <= 0.0 or half_length < 0.0:
        raise ValueError(f"capsule needs radius > 0 and half_length >= 0, got {radius}, {half_length}")
    theta = np.linspace(-np.pi / 2, 0.0, cap_rings + 1)  # bottom hemisphere, pole to equator
    bottom = np.stack([radius * np.cos(theta), -half_length + radius * np.sin(theta)], axis=1)
    phi = np.linspace(0.0, np.pi / 2, cap_rings + 1)  # top hemisphere, equator to pole
    top = np.stack([radius * np.cos(phi), half_length + radius * np.sin(phi)], axis=1)
    profile = np.vstack([bottom, top])
    profile[0, 0] = profile[-1, 0] = 0.0
    return _lathe(profile, segments)


def cylinder_mesh(radius: float, length: float, *, segments: int = 32) -> TriangleMesh:
    """A closed cylinder of ``radius`` [m] and ``length`` [m] along local z, centred on the origin."""
    if radius <= 0.0 or length <= 0.0:
        raise ValueError(f"cylinder needs radius > 0 and length > 0, got {radius}, {length}")
    h = length / 2.0
    profile = np.array([[0.0, -h], [radius, -h], [radius, h], [0.0, h]])
    return _lathe(profile, segments)


def cone_mesh(apex_half_angle: float, height: float, *, segments: int = 32) -> TriangleMesh:
    """A cone with its apex at the origin opening along local +z to a disc at z = ``height`` [m].

    ``apex_half_angle`` [rad] is half the full opening (a camera's half field of view).
    """
    if not 0.0 < apex_half_angle < np.pi / 2 or height <= 0.0:
        raise ValueError("cone needs 0 < half angle < π/2 and height > 0")
    r = height * np.tan(apex_half_angle)
    eps = 1e-9  # the apex ring: lathe profiles start on the axis
    profile = np.array([[0.0, 0.0], [eps, 0.0], [r, height], [0.0, height]])
    return _lathe(profile, segments)


def segment_pose(a: Array, b: Array) -> tuple[Array, Array]:
    """Pose (position (3,) [m], wxyz (4,)) of a frame at the midpoint of segment a→b with +z along it.

    A zero-length segment (a sphere) keeps the identity orientation.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    centre = 0.5 * (a + b)
    d = b - a
    n = float(np.linalg.norm(d))
    if n < 1e-9:
        return centre, np.array([1.0, 0.0, 0.0, 0.0])
    z = d / n
    # any x orthogonal to z, then y = z × x: a right-handed rotation whose third column is z
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=1)
    return centre, matrix_to_quat(R)
