"""Results of the closed-form inverse kinematics: every branch, and the one branch chosen per pose."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class OpwSolutions:
    """All 8 OPW branches for n poses.

    Branch k (0..7): shoulder ``(k // 2) % 2`` (0 = wrist centre in front of axis 1, 1 = behind, q1 + π),
    elbow ``k % 2`` (0: θ3 + ψ3 ≥ 0, 1: ≤ 0), wrist ``k // 4`` (1 = flipped: q4 + π, −q5, q6 + π).
    """

    q: Array
    """(n, 8, 6) joint angles [rad] in the robot's zero; NaN where the branch is not valid."""
    valid: BoolArray
    """(n, 8) the branch reaches the pose (its FK is within 1e-9 m and 1e-9 rad of it)."""


@dataclass(frozen=True)
class IkSolution:
    """One configuration per pose: the valid branch nearest a reference."""

    q: Array
    """(n, 6) joint angles [rad]; NaN rows where the pose is unreachable."""
    reachable: BoolArray
    """(n,) a valid branch exists."""
    branch: IntArray
    """(n,) index of the chosen branch in :class:`OpwSolutions` (0..7), −1 where unreachable."""
