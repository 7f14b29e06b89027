"""Time parameterisation of a joint path: one joint command per communication period (§V: T_c).

Each segment ``a → b`` (Δ = b − a) is travelled as a straight, synchronised joint line at the speed of its
slowest-to-arrive joint, in ``n = ⌈max_j |Δ_j| / (v_max_j·dt)⌉`` equal steps::

    q_i = a + (i / n)·Δ,   i = 1..n          (|Δ_j| / n ≤ v_max_j·dt for every joint j)

so every step is within ``v_max·dt``, the arm stops at each waypoint's corner for no time (the command rate
is the speed limit), and the last command is exactly the goal. The commands are the per-tick targets of the
caller.

With acceleration limits (``a_max``) each segment is travelled from rest to rest instead, its speed along the
line ramping at the limiting joint's a_max (:func:`~robots.planning.joint_acceleration.segment_commands`):
the arm stops at every corner, so a stop from any command stays on the planned (collision-free) segment.
"""

from __future__ import annotations

import itertools

import numpy as np
import numpy.typing as npt

from robots.errors import InvalidInputError
from robots.planning.joint_acceleration import braking_path, segment_commands
from robots.planning.joint_path import JointPath, path_length_rad

Array = npt.NDArray[np.float64]


def time_parameterize(
    path: JointPath, v_max: npt.ArrayLike, dt_s: float, a_max: npt.ArrayLike | None = None
) -> Array:
    """(n, 6) joint commands [rad], one per period ``dt_s`` [s], from after ``path.start`` to ``path.goal``.

    Args:
        path: the planned path (its waypoints (m, 6) [rad]).
        v_max: (6,) joint speed limits [rad/s], positive.
        dt_s: the communication period T_c [s], positive.
        a_max: (6,) joint acceleration limits [rad/s²] (None or inf: none): each segment from rest to rest.

    Returns:
        (n, 6) commands; consecutive commands (and the first from ``path.start``) differ by at most
        ``v_max·dt_s`` per joint, the last row equals ``path.goal`` exactly. A path of zero length gives
        the goal once (n = 1).
    """
    v = np.asarray(v_max, dtype=np.float64)
    if v.shape != (6,) or not np.all(np.isfinite(v)) or np.any(v <= 0.0):
        raise InvalidInputError("v_max", f"expected 6 finite positive speeds [rad/s], got {v}")
    if not (np.isfinite(dt_s) and dt_s > 0.0):
        raise InvalidInputError("dt_s", f"must be a positive period [s], got {dt_s}")
    W = np.asarray(path.waypoints, dtype=np.float64)
    if W.ndim != 2 or W.shape[1] != 6 or W.shape[0] < 1 or not np.all(np.isfinite(W)):
        raise InvalidInputError("path.waypoints", f"expected finite (m, 6) joints [rad], got {W.shape}")
    reach = v * dt_s  # [rad] per period
    pieces: list[Array] = []
    if a_max is not None and np.isfinite(np.asarray(a_max, dtype=np.float64)).any():
        acc = np.asarray(a_max, dtype=np.float64)
        pieces = [segment_commands(a, b, v, acc, dt_s) for a, b in itertools.pairwise(W)]
        pieces = [p for p in pieces if p.shape[0]]
        if not pieces:
            return W[-1:].copy()
        # one period at rest on each corner: the arm lands on it at ≤ a_max·T_c and leaves it from rest
        # (landing and leaving in one period could change the speed by twice that)
        rested = [np.vstack([p, p[-1:]]) for p in pieces[:-1]] + [pieces[-1]]
        return np.concatenate(rested, axis=0)
    for a, b in itertools.pairwise(W):
        delta = b - a
        ratio = float(np.max(np.abs(delta) / reach))
        if ratio == 0.0:
            continue
        n = max(1, int(np.ceil(ratio)))  # |Δ_j| / n ≤ v_max_j·dt
        frac = np.arange(1, n + 1, dtype=np.float64)[:, None] / n
        seg = a + frac * delta
        seg[-1] = b  # exactly on the waypoint
        pieces.append(seg)
    if not pieces:
        return W[-1:].copy()
    out = np.concatenate(pieces, axis=0)
    out[-1] = W[-1]
    return out


PLAN_START_TOLERANCE_RAD = 1.0
"""A worker's plan is followed only if it starts this close to the arm's last command, per joint [rad]. The plan
starts at the joints measured for the selection; by the time it arrives an arm moving at its speed limits is up
to ~0.8 rad further (one period plus the worker's time). The join back to the plan's start retraces about that
motion, which the guard checked as the arm made it (and checks again)."""


def commands_joining_plan(
    q_last: npt.ArrayLike,
    waypoints: npt.ArrayLike,
    v_max: npt.ArrayLike,
    dt_s: float,
    *,
    v_last: npt.ArrayLike | None = None,
    a_max: npt.ArrayLike | None = None,
) -> Array | None:
    """(n, 6) per-tick commands [rad] from the arm's last command ``q_last`` (6,) along a worker's plan
    ``waypoints`` (m, 6) (a straight joined segment first, see :data:`PLAN_START_TOLERANCE_RAD`), or None when
    the plan starts farther than that from ``q_last``.

    With acceleration limits ``a_max`` (6,) [rad/s²] an arm still moving (``v_last`` (6,) [rad/s]) first
    brakes to rest along the stop the guard checked when its last command was accepted, and the plan is
    joined from there (every segment from rest to rest, :func:`time_parameterize`)."""
    q = np.asarray(q_last, dtype=np.float64)
    W = np.asarray(waypoints, dtype=np.float64)
    if float(np.max(np.abs(W[0] - q))) > PLAN_START_TOLERANCE_RAD:
        return None
    brake = np.empty((0, 6))
    if a_max is not None and v_last is not None:
        brake = braking_path(q, v_last, a_max, dt_s)
    start = brake[-1] if brake.shape[0] else q
    joined = np.vstack([start, W])
    plan = time_parameterize(JointPath(joined, path_length_rad(joined), 0.0), v_max, dt_s, a_max)
    # the stop's last step leaves at most a_max·T_c to shed: one period at rest before the plan moves off
    return np.vstack([brake, brake[-1:], plan]) if brake.shape[0] else plan
