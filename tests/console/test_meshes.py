"""Meshes drawn by the console: closed, the right size, and posed along the capsule's axis."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from console.meshes import capsule_mesh, cone_mesh, cylinder_mesh, segment_pose
from robots.geometry.se3 import quat_to_matrix

finite = st.floats(-2.0, 2.0, allow_nan=False)


def _closed(faces: np.ndarray) -> bool:
    """Every edge is shared by exactly two faces, in opposite directions (a closed, oriented surface)."""
    edges: dict[tuple[int, int], int] = {}
    for f in faces:
        for i in range(3):
            e = (int(f[i]), int(f[(i + 1) % 3]))
            edges[e] = edges.get(e, 0) + 1
    return all(n == 1 and edges.get((b, a)) == 1 for (a, b), n in edges.items())


def _volume(mesh) -> float:
    v = mesh.vertices.astype(np.float64)[mesh.faces]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def test_capsule_is_closed_and_has_the_capsule_volume() -> None:
    r, h = 0.05, 0.2
    m = capsule_mesh(r, h, segments=64, cap_rings=16)
    assert _closed(m.faces)
    extent = m.vertices.max(axis=0) - m.vertices.min(axis=0)
    np.testing.assert_allclose(extent, [2 * r, 2 * r, 2 * h + 2 * r], atol=1e-6)
    exact = np.pi * r**2 * 2 * h + 4 / 3 * np.pi * r**3
    assert abs(_volume(m) - exact) / exact < 0.02  # positive: faces point outward


def test_cylinder_and_cone_are_closed_with_outward_faces() -> None:
    c = cylinder_mesh(0.1, 0.5, segments=96)
    assert _closed(c.faces)
    assert abs(_volume(c) - np.pi * 0.01 * 0.5) / (np.pi * 0.01 * 0.5) < 0.01
    k = cone_mesh(np.radians(20.0), 1.0, segments=96)
    assert _closed(k.faces)
    assert _volume(k) > 0.0
    assert np.isclose(k.vertices[:, 2].max(), 1.0)


def test_bad_shapes_are_refused() -> None:
    for bad in ((0.0, 0.1), (-0.1, 0.1), (0.1, -0.1)):
        try:
            capsule_mesh(*bad)
        except ValueError:
            continue
        raise AssertionError(f"capsule {bad} accepted")


@settings(max_examples=200, deadline=None)
@given(st.tuples(finite, finite, finite), st.tuples(finite, finite, finite))
def test_segment_pose_puts_local_z_along_the_segment(a: tuple, b: tuple) -> None:
    a_, b_ = np.asarray(a), np.asarray(b)
    p, q = segment_pose(a_, b_)
    R = quat_to_matrix(q)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) > 0.0
    np.testing.assert_allclose(p, (a_ + b_) / 2, atol=1e-12)
    d = b_ - a_
    if np.linalg.norm(d) > 1e-6:
        half = np.linalg.norm(d) / 2
        np.testing.assert_allclose(p + R[:, 2] * half, b_, atol=1e-7)
        np.testing.assert_allclose(p - R[:, 2] * half, a_, atol=1e-7)
