"""The one compiled segment–segment kernel against independent references.

References: a dense sampling of both segments (the true minimum is at most the sampled one and at least it
minus the sampling step), and the numpy closed form the command guard used before the kernel (Ericson's
clamped closest points without the end point candidates), which is a feasible pair: the kernel is never
farther than it. Degenerate segments (points), parallel, collinear and crossing pairs included.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robots.collision.segment_distance import (
    capsule_distances,
    capsule_pair_distances,
    capsule_surface_distances,
    segment_distances,
    segment_parameters,
)

coords = st.floats(-1.0, 1.0, allow_nan=False, width=64)
points = arrays(np.float64, (3,), elements=coords)


@st.composite
def segment_pairs(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    """Random segments and the hard cases: parallel, collinear, crossing, zero-length (one or both)."""
    p1, q1, p2, q2 = (draw(points) for _ in range(4))
    case = draw(st.sampled_from(["random", "parallel", "collinear", "crossing", "point_a", "point_b", "points"]))
    if case == "parallel":
        q2 = p2 + draw(st.floats(-2.0, 2.0)) * (q1 - p1)
    elif case == "collinear":
        p2 = p1 + draw(st.floats(-2.0, 2.0)) * (q1 - p1)
        q2 = p1 + draw(st.floats(-2.0, 2.0)) * (q1 - p1)
    elif case == "crossing":  # segment b passes through a point of segment a
        x = p1 + draw(st.floats(0.0, 1.0)) * (q1 - p1)
        t = draw(st.floats(0.05, 0.95))
        p2, q2 = x - t * (q2 - p2), x + (1.0 - t) * (q2 - p2)
    if case in ("point_a", "points"):
        q1 = p1.copy()
    if case in ("point_b", "points"):
        q2 = p2.copy()
    return np.stack([p1, q1]), np.stack([p2, q2])


def _sampled(a: np.ndarray, b: np.ndarray, k: int = 401) -> tuple[float, float]:
    """(sampled minimum distance [m], sampling step [m]) over k points on each segment."""
    s = np.linspace(0.0, 1.0, k)[:, None]
    pa = a[0] + s * (a[1] - a[0])
    pb = b[0] + s * (b[1] - b[0])
    d = float(np.linalg.norm(pa[:, None] - pb[None], axis=-1).min())
    step = max(float(np.linalg.norm(a[1] - a[0])), float(np.linalg.norm(b[1] - b[0]))) / (k - 1)
    return d, step


def _guard_formula(P: np.ndarray, Q: np.ndarray) -> float:
    """The command guard's former closed form (one pair), kept here as an independent reference."""
    eps = 1e-12
    d1, d2, r = P[1] - P[0], Q[1] - Q[0], P[0] - Q[0]
    a, e, b, c, f = d1 @ d1, d2 @ d2, d1 @ d2, d1 @ r, d2 @ r
    if a <= eps and e <= eps:
        s, t = 0.0, 0.0
    elif a <= eps:
        s, t = 0.0, float(np.clip(f / e, 0.0, 1.0))
    elif e <= eps:
        s, t = float(np.clip(-c / a, 0.0, 1.0)), 0.0
    else:
        denom = a * e - b * b
        s = float(np.clip((b * f - c * e) / denom, 0.0, 1.0)) if denom > eps else 0.0
        t = (b * s + f) / e
        if t < 0.0:
            s, t = float(np.clip(-c / a, 0.0, 1.0)), 0.0
        elif t > 1.0:
            s, t = float(np.clip((b - c) / a, 0.0, 1.0)), 1.0
    return float(np.linalg.norm(P[0] + s * d1 - (Q[0] + t * d2)))


@settings(max_examples=400, deadline=None)
@given(segment_pairs())
def test_distance_is_the_sampled_minimum(pair: tuple[np.ndarray, np.ndarray]) -> None:
    a, b = pair
    d = float(segment_distances(a, b).distance)
    sampled, step = _sampled(a, b)
    assert d <= sampled + 1e-9  # never above a pair of points on the segments (1 nm: a point)
    assert d >= sampled - step - 1e-9  # and within the sampling resolution of it


@settings(max_examples=400, deadline=None)
@given(segment_pairs())
def test_never_farther_than_the_guards_former_formula(pair: tuple[np.ndarray, np.ndarray]) -> None:
    a, b = pair
    d = float(segment_distances(a, b).distance)
    assert d <= _guard_formula(a, b) + 1e-9


@settings(max_examples=200, deadline=None)
@given(segment_pairs(), st.floats(0.0, 0.2), st.floats(0.0, 0.2))
def test_parameters_and_witnesses_realise_the_distance(
    pair: tuple[np.ndarray, np.ndarray], ra: float, rb: float
) -> None:
    a, b = pair
    s, t = segment_parameters(a, b)
    assert 0.0 <= float(s) <= 1.0
    assert 0.0 <= float(t) <= 1.0
    cp = segment_distances(a, b)
    np.testing.assert_allclose(cp.point_a, a[0] + float(s) * (a[1] - a[0]), atol=1e-15)
    np.testing.assert_allclose(cp.point_b, b[0] + float(t) * (b[1] - b[0]), atol=1e-15)
    assert float(np.linalg.norm(cp.point_a - cp.point_b)) == pytest.approx(float(cp.distance), abs=1e-12)
    caps = capsule_distances(a, ra, b, rb)
    assert float(caps.distance) == float(cp.distance) - ra - rb
    if float(cp.distance) > 1e-9:  # witnesses moved out by each radius along the axis-to-axis direction
        assert float(np.linalg.norm(caps.point_a - cp.point_a)) == pytest.approx(ra, abs=1e-12)
        assert float(np.linalg.norm(caps.point_b - cp.point_b)) == pytest.approx(rb, abs=1e-12)


def test_degenerate_parallel_and_crossing_cases() -> None:
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    point = np.array([[0.5, 0.0, 0.4], [0.5, 0.0, 0.4]])
    assert float(segment_distances(x, point).distance) == pytest.approx(0.4, abs=1e-15)
    assert float(segment_distances(point, x).distance) == pytest.approx(0.4, abs=1e-15)
    assert float(segment_distances(point, point).distance) == 0.0
    beyond = np.array([[2.0, 3.0, 0.0], [2.0, 3.0, 0.0]])  # nearest the end point (1, 0, 0)
    assert float(segment_distances(x, beyond).distance) == pytest.approx(np.hypot(1.0, 3.0), abs=1e-15)
    parallel = x + np.array([0.5, 0.3, 0.0])  # overlapping half
    assert float(segment_distances(x, parallel).distance) == pytest.approx(0.3, abs=1e-15)
    apart = x + np.array([1.5, 0.3, 0.0])  # parallel, not overlapping: end point to end point
    assert float(segment_distances(x, apart).distance) == pytest.approx(np.hypot(0.5, 0.3), abs=1e-15)
    reversed_ = apart[::-1].copy()
    assert float(segment_distances(x, reversed_).distance) == pytest.approx(np.hypot(0.5, 0.3), abs=1e-15)
    crossing = np.array([[0.2, -1.0, 0.0], [0.2, 1.0, 0.0]])
    assert float(segment_distances(x, crossing).distance) == 0.0
    skew = crossing + np.array([0.0, 0.0, 0.25])
    cp = segment_distances(x, skew)
    assert float(cp.distance) == pytest.approx(0.25, abs=1e-15)
    np.testing.assert_allclose(cp.point_a, [0.2, 0.0, 0.0], atol=1e-15)


@settings(max_examples=50, deadline=None)
@given(
    arrays(np.float64, (4, 2, 3), elements=coords),
    arrays(np.float64, (3, 2, 3), elements=coords),
    arrays(np.float64, (4,), elements=st.floats(0.0, 0.1)),
    arrays(np.float64, (3,), elements=st.floats(0.0, 0.1)),
)
def test_pair_matrix_is_the_broadcast_query_to_the_bit(
    A: np.ndarray, B: np.ndarray, ra: np.ndarray, rb: np.ndarray
) -> None:
    A[0, 1] = A[0, 0]  # a point among them
    D = capsule_pair_distances(A, ra, B, rb)
    np.testing.assert_array_equal(D, capsule_surface_distances(A[:, None], ra[:, None], B[None], rb[None]))
    rows, cols = np.array([0, 3, 2]), np.array([2, 0, 2])
    some = capsule_pair_distances(A, ra, B, rb, pairs=(rows, cols))
    np.testing.assert_array_equal(some[rows, cols], D[rows, cols])
    some[rows, cols] = np.inf
    assert np.all(np.isinf(some))


def test_bad_input_is_refused() -> None:
    seg = np.zeros((2, 2, 3))
    with pytest.raises(ValueError, match=r"\(ca, 2, 3\)"):
        capsule_pair_distances(seg, np.zeros(3), seg, np.zeros(2))
    with pytest.raises(ValueError, match="out of range"):
        capsule_pair_distances(seg, np.zeros(2), seg, np.zeros(2), pairs=(np.array([2]), np.array([0])))
    with pytest.raises(ValueError, match=r"\(\.\.\., 2, 3\)"):
        capsule_surface_distances(np.zeros((2, 3, 3)), 0.1, seg, 0.1)
