"""capsule_surface_distances is capsule_distances(...).distance, to the bit, without the witness points."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robots.collision.segment_distance import capsule_distances, capsule_surface_distances

_coord = st.floats(min_value=-2.0, max_value=2.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    A=arrays(np.float64, (3, 1, 2, 3), elements=_coord),
    B=arrays(np.float64, (1, 4, 2, 3), elements=_coord),
    ra=st.floats(min_value=0.0, max_value=0.2),
    rb=st.floats(min_value=0.0, max_value=0.2),
)
def test_surface_distances_equal_capsule_distances(A: np.ndarray, B: np.ndarray, ra: float, rb: float) -> None:
    B = B.copy()
    B[0, 0, 1] = B[0, 0, 0]  # a degenerate segment (a sphere) in every batch
    B[0, 1] = A[0, 0] + 0.5  # a segment parallel to A[0]
    expected = capsule_distances(A, ra, B, rb).distance
    got = capsule_surface_distances(A, ra, B, rb)
    assert got.shape == (3, 4)
    np.testing.assert_array_equal(got, expected)


def test_single_pair_is_a_scalar_batch() -> None:
    a = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    b = np.array([[0.5, 1.0, 0.0], [0.5, 2.0, 0.0]])
    d = capsule_surface_distances(a, 0.1, b, 0.2)
    assert d.shape == ()
    assert abs(float(d) - 0.7) < 1e-15
