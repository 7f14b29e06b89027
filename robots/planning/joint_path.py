"""A planned joint-space path: straight joint lines between waypoints (§G, beyond the paper).

The arm travels each segment ``waypoints[k] → waypoints[k+1]`` as a straight joint-space line (all joints
synchronised, :mod:`robots.planning.joint_motion`); :func:`robots.planning.path_timing.time_parameterize`
turns the path into one command per communication period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


def path_length_rad(waypoints: npt.ArrayLike) -> float:
    """Σ_k ‖w_{k+1} − w_k‖₂ of waypoints (m, 6) [rad]: the path's length in joint space."""
    W = np.asarray(waypoints, dtype=np.float64)
    if W.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(W, axis=0), axis=1).sum())


@dataclass(frozen=True)
class JointPath:
    """A collision-free joint-space path from a start to a goal configuration."""

    waypoints: Array
    """(m, 6) [rad], m ≥ 2: ``waypoints[0]`` is the start, ``waypoints[-1]`` exactly the goal."""
    length_rad: float
    """Σ of the Euclidean joint-space lengths of the segments [rad]."""
    planning_time_s: float
    """Wall-clock time the planner took [s]."""

    @property
    def start(self) -> Array:
        """(6,) first waypoint [rad]."""
        return self.waypoints[0]

    @property
    def goal(self) -> Array:
        """(6,) last waypoint [rad]."""
        return self.waypoints[-1]

    @property
    def is_straight(self) -> bool:
        """The path is the single straight joint line from start to goal."""
        return self.waypoints.shape[0] == 2
