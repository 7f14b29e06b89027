"""Capsule–capsule distances (the command guard's arm-vs-arm pairs) agree with coal's capsules."""

from __future__ import annotations

import coal
import numpy as np

from robots.collision.segment_distance import capsule_pair_distances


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
