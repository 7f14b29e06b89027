"""Batched segment/capsule distances against coal's capsule–capsule distance and geometric invariants."""

from __future__ import annotations

import coal
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robots.collision.segment_distance import (
    capsule_distances,
    capsule_sphere_distances,
    point_segment_distances,
    segment_distances,
)

coords = st.floats(-1.0, 1.0, allow_nan=False, width=64)
points = arrays(np.float64, (3,), elements=coords)
radii = st.floats(0.01, 0.3)


def _segment(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.stack([p, q])


@st.composite
def segment_pairs(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    """Random segments plus the hard cases: parallel, crossing, collinear, zero-length."""
    p1, q1, p2, q2 = (draw(points) for _ in range(4))
    case = draw(st.sampled_from(["random", "parallel", "crossing", "collinear", "point_a", "point_b", "points"]))
    if case == "parallel":
        q2 = p2 + draw(st.floats(-2.0, 2.0)) * (q1 - p1)
    elif case == "crossing":
        s, t = draw(st.floats(0.0, 1.0)), draw(st.floats(0.0, 1.0))
        x = p1 + s * (q1 - p1)  # segment b passes through a point of segment a
        p2 = x - t * (q2 - p2)
        q2 = p2 + (q2 - x) / max(1.0 - t, 1e-3) if t < 1.0 else p2
    elif case == "collinear":
        p2 = p1 + draw(st.floats(-2.0, 2.0)) * (q1 - p1)
        q2 = p1 + draw(st.floats(-2.0, 2.0)) * (q1 - p1)
    if case in ("point_a", "points"):
        q1 = p1.copy()
    if case in ("point_b", "points"):
        q2 = p2.copy()
    return _segment(p1, q1), _segment(p2, q2)


def _coal_capsule(seg: np.ndarray, radius: float) -> tuple[coal.Capsule, coal.Transform3s]:
    axis = seg[1] - seg[0]
    length = float(np.linalg.norm(axis))
    z = axis / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = helper - helper.dot(z) * z
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    return coal.Capsule(radius, length), coal.Transform3s(R, 0.5 * (seg[0] + seg[1]))


def _brute_force(a: np.ndarray, b: np.ndarray, k: int = 201) -> float:
    s = np.linspace(0.0, 1.0, k)[:, None]
    pa = a[0] + s * (a[1] - a[0])
    pb = b[0] + s * (b[1] - b[0])
    return float(np.linalg.norm(pa[:, None] - pb[None], axis=-1).min())


@settings(max_examples=300, deadline=None)
@given(segment_pairs(), radii, radii)
def test_capsule_distance_equals_coal(pair: tuple[np.ndarray, np.ndarray], ra: float, rb: float) -> None:
    a, b = pair
    ours = capsule_distances(a, ra, b, rb)
    ca, ta = _coal_capsule(a, ra)
    cb, tb = _coal_capsule(b, rb)
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    d_coal = coal.distance(ca, ta, cb, tb, req, res)
    if d_coal > 0.0:  # separated: coal is exact and must agree to GJK precision
        assert float(ours.distance) == pytest.approx(d_coal, abs=1e-6)
    else:  # penetrating: both say so; ours is the axis-distance estimate, never shallower than coal's depth
        assert float(ours.distance) <= 1e-6
        assert float(ours.distance) <= d_coal + 1e-6


@settings(max_examples=300, deadline=None)
@given(segment_pairs())
def test_witness_points_lie_on_segments_and_realise_the_distance(pair: tuple[np.ndarray, np.ndarray]) -> None:
    a, b = pair
    cp = segment_distances(a, b)
    assert float(np.linalg.norm(cp.point_a - cp.point_b)) == pytest.approx(float(cp.distance), abs=1e-12)
    for seg, p in ((a, cp.point_a), (b, cp.point_b)):
        on = point_segment_distances(p, seg)
        assert float(on.distance) < 1e-8  # a segment under 1 nm is measured as its start point
    # no pair of points on the segments is closer (sampled brute force)
    # (a segment shorter than 1 nm is taken as its start point: error ≤ 1 nm by design)
    assert float(cp.distance) <= _brute_force(a, b) + 1e-9


def test_parallel_overlapping_segments_report_their_gap() -> None:
    a = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    b = np.array([[0.5, 0.3, 0.0], [1.5, 0.3, 0.0]])
    cp = segment_distances(a, b)
    assert float(cp.distance) == pytest.approx(0.3)
    assert cp.point_a[1] == pytest.approx(0.0)
    assert 0.5 - 1e-12 <= cp.point_a[0] <= 1.0 + 1e-12


def test_crossing_segments_touch_and_capsules_penetrate_by_both_radii() -> None:
    a = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    b = np.array([[0.2, -1.0, 0.0], [0.2, 1.0, 0.0]])
    assert float(segment_distances(a, b).distance) == pytest.approx(0.0, abs=1e-15)
    assert float(capsule_distances(a, 0.05, b, 0.1).distance) == pytest.approx(-0.15)


def test_zero_length_segments_are_points() -> None:
    p = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    seg = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert float(segment_distances(p, seg).distance) == pytest.approx(1.0)
    assert float(segment_distances(seg, p).distance) == pytest.approx(1.0)
    q = np.array([[3.0, 4.0, 1.0], [3.0, 4.0, 1.0]])
    assert float(segment_distances(p, q).distance) == pytest.approx(5.0)


def test_capsule_sphere_surface_witnesses() -> None:
    seg = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    cp = capsule_sphere_distances(seg, 0.1, np.array([1.0, 0.0, 0.5]), 0.2)
    assert float(cp.distance) == pytest.approx(0.7)
    np.testing.assert_allclose(cp.point_a, [0.1, 0.0, 0.5])
    np.testing.assert_allclose(cp.point_b, [0.8, 0.0, 0.5])


def test_batched_broadcast_equals_pairwise() -> None:
    rng = np.random.default_rng(7)
    A = rng.normal(size=(5, 4, 2, 3))
    B = rng.normal(size=(6, 2, 3))
    d = segment_distances(A[:, :, None], B[None, None]).distance
    assert d.shape == (5, 4, 6)
    for i, j, k in [(0, 0, 0), (4, 3, 5), (2, 1, 3)]:
        assert d[i, j, k] == pytest.approx(float(segment_distances(A[i, j], B[k]).distance))


def test_bad_shape_is_refused() -> None:
    with pytest.raises(ValueError, match=r"\(\.\.\., 2, 3\)"):
        segment_distances(np.zeros((3, 3)), np.zeros((2, 3)))


def test_near_collinear_segments_sharing_an_end_point_touch() -> None:
    """Found by hypothesis: the expanded distance form cancelled and reported 6.4e-9 m for a shared end point."""
    a = np.array([[0.625, 0.0, 0.0], [4.49e-9, 4.49e-9, 4.49e-9]])
    b = np.array([[0.625, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert segment_distances(a, b).distance == pytest.approx(0.0, abs=1e-12)
