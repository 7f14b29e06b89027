"""Segment/capsule distance: agrees with coal and with a dense sampling of both segments."""

from __future__ import annotations

import coal
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robots.safety.capsule_distance import capsule_pair_distances, segment_distances

segments = arrays(np.float64, (2, 3), elements=st.floats(-1.0, 1.0, allow_nan=False))


def _sampled_distance(P: np.ndarray, Q: np.ndarray, n: int = 201) -> float:
    s = np.linspace(0.0, 1.0, n)
    p = P[0] + s[:, None] * (P[1] - P[0])
    q = Q[0] + s[:, None] * (Q[1] - Q[0])
    return float(np.min(np.linalg.norm(p[:, None] - q[None], axis=-1)))


@settings(max_examples=200, deadline=None)
@given(P=segments, Q=segments)
def test_matches_dense_sampling(P: np.ndarray, Q: np.ndarray) -> None:
    d = float(segment_distances(P, Q))
    sampled = _sampled_distance(P, Q)
    # the closed form is exact: never above the sampled minimum, and within the sampling resolution of it
    assert d <= sampled + 1e-6  # degenerate (sub-µm) segments are treated as points
    step = max(np.linalg.norm(P[1] - P[0]), np.linalg.norm(Q[1] - Q[0])) / 200
    assert d >= sampled - step - 1e-9


def _coal_capsule_distance(P: np.ndarray, r1: float, Q: np.ndarray, r2: float) -> float:
    def shape_and_pose(S: np.ndarray, r: float) -> tuple[coal.Capsule, coal.Transform3s]:
        axis = S[1] - S[0]
        length = float(np.linalg.norm(axis))
        z = axis / length
        x = np.cross(z, [1.0, 0.0, 0.0])
        if np.linalg.norm(x) < 1e-6:
            x = np.cross(z, [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        R = np.column_stack([x, np.cross(z, x), z])
        return coal.Capsule(r, length), coal.Transform3s(R, 0.5 * (S[0] + S[1]))

    g1, T1 = shape_and_pose(P, r1)
    g2, T2 = shape_and_pose(Q, r2)
    res = coal.DistanceResult()
    coal.distance(g1, T1, g2, T2, coal.DistanceRequest(), res)
    return float(res.min_distance)


def test_capsules_agree_with_coal() -> None:
    rng = np.random.default_rng(3)
    A = rng.uniform(-0.5, 0.5, (4, 2, 3))
    B = rng.uniform(-0.5, 0.5, (3, 2, 3)) + np.array([0.0, 0.0, 1.0])
    ra = rng.uniform(0.01, 0.08, 4)
    rb = rng.uniform(0.01, 0.08, 3)
    D = capsule_pair_distances(A, ra, B, rb)
    assert D.shape == (4, 3)
    for i in range(4):
        for j in range(3):
            expected = _coal_capsule_distance(A[i], ra[i], B[j], rb[j])
            if expected > 0.0:
                assert abs(D[i, j] - expected) < 1e-6


def test_parallel_and_degenerate_segments() -> None:
    P = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    Q = np.array([[0.5, 0.3, 0.0], [2.0, 0.3, 0.0]])
    assert abs(segment_distances(P, Q) - 0.3) < 1e-12
    point = np.array([[0.5, 0.0, 0.4], [0.5, 0.0, 0.4]])
    assert abs(segment_distances(P, point) - 0.4) < 1e-12
    assert abs(segment_distances(point, point)) < 1e-12
