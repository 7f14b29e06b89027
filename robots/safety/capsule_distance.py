"""The command guard's arm-to-arm capsule distances: wrappers of :mod:`robots.collision.segment_distance`.

A capsule is a segment ``(a, b)`` swept by a sphere of radius ``r``; the distance between two capsules is the
distance between their axis segments minus both radii (negative: penetration). The segment–segment distance
is the one compiled kernel of :mod:`robots.collision.segment_distance` (Ericson's clamped closest points with
the end point candidates): the guard, the planners and the selection cycle measure with the same formula.

The guard needs every capsule pair of two arms with its own margin (two grippers on the shared cube get the
smaller handover margin), which a per-link "nearest obstacle" query cannot give.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robots.collision import segment_distance
from robots.collision.segment_distance import capsule_pair_distances

Array = npt.NDArray[np.float64]

__all__ = ["capsule_pair_distances", "segment_distances"]


def segment_distances(P: npt.ArrayLike, Q: npt.ArrayLike) -> Array:
    """Distance [m] between segments, broadcast over leading axes.

    Args:
        P: (..., 2, 3) start/end points of the first segments [m].
        Q: (..., 2, 3) start/end points of the second segments [m].

    Returns:
        (...,) the smallest distance between a point of P and a point of Q [m]
        (``robots.collision.segment_distance.segment_distances(P, Q).distance``).
    """
    return segment_distance.segment_distances(P, Q).distance
