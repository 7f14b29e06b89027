"""Acceleration limits on the streamed joint commands, and the braking path every command must leave free.

One command per communication period T_c; the commanded joint velocity of a command is its step over the
period, ``v_k = (q_k − q_{k−1}) / T_c``. With acceleration limits a_max (``RobotConfig.joint_accelerations``)
every command keeps, per joint j::

    |v_k,j − v_{k−1},j| ≤ a_max,j·T_c          (and |v_k,j| ≤ v_max,j, the speed limit)

**Braking.** From a command (q, v) the arm brakes along its current joint direction, every joint slowing by
the same factor each period (a synchronised stop: the arm keeps to the joint-space line it was on, the joint
that needs longest sets the pace and changes its speed by exactly ``a_max·T_c``)::

    β = max(0, 1 − min_j a_max,j·T_c / |v_j|),    v ← β·v,    q ← q + v·T_c

until v = 0. :func:`braking_path` lists those commands. The law is its own tail: the braking path of any of its
commands is the rest of it, so a command whose braking path was checked (the guard does it before accepting
the command) can be followed by the first braking step, and that one by the next, without a new check.
Stopping distance of joint j from speed v with n = ⌈|v_lim| / (a_lim·T_c)⌉ periods (the limiting joint's)::

    d_j ≈ |v_j|·T_c·(n − 1)/2        (exact: Σ_k β^k |v_j| T_c over the periods)

**Free motion toward a goal** (:func:`accel_limited_step`, idle arms and joint legs): each joint's velocity
moves toward the reference's by at most ``a_max·T_c``, and never above the speed from which it can still stop
at the goal with its a_max (the discrete stopping rule below), so the arm arrives at rest.

With ``a_max = inf`` (acceleration limits off) every function here reduces to the speed-only stepping of
:mod:`robots.planning.joint_motion`: braking takes one period (the arm stops dead).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

_STOPPED_RAD_S = 1e-12
"""A joint velocity below this counts as at rest [rad/s]."""

MAX_BRAKING_STEPS = 10_000
"""A braking path never lists more periods than this (a_max so small the arm never stops is a cell error)."""


def command_velocity(q_prev: npt.ArrayLike, q_last: npt.ArrayLike, dt_s: float) -> Array:
    """(6,) the commanded joint velocity of ``q_last`` after ``q_prev`` [rad/s]: ``(q_last − q_prev) / dt``."""
    return np.asarray((np.asarray(q_last, dtype=np.float64) - np.asarray(q_prev, dtype=np.float64)) / dt_s)


def braking_factor(v: Array, a_max: Array, dt_s: float) -> float:
    """β ∈ [0, 1): the factor the synchronised stop scales the velocity ``v`` (6,) [rad/s] by in one period
    (see module; 0 when every joint can stop within one period)."""
    speed = np.abs(v)
    moving = speed > _STOPPED_RAD_S
    if not moving.any():
        return 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        drop = float(np.min(np.where(moving, a_max * dt_s / np.where(moving, speed, 1.0), np.inf)))
    return max(0.0, 1.0 - drop)


def braking_path(q: npt.ArrayLike, v: npt.ArrayLike, a_max: npt.ArrayLike, dt_s: float) -> Array:
    """(n, 6) the commands [rad] after ``q`` (6,) of the synchronised stop from velocity ``v`` (6,) [rad/s]
    (see module), one per period ``dt_s`` [s], the last at rest (n = 0: already at rest).

    Every step changes each joint's velocity by at most ``a_max·dt`` (the limiting joint by exactly that)."""
    q_k = np.asarray(q, dtype=np.float64).copy()
    v_k = np.asarray(v, dtype=np.float64).copy()
    a = np.asarray(a_max, dtype=np.float64)
    rows: list[Array] = []
    for _ in range(MAX_BRAKING_STEPS):
        beta = braking_factor(v_k, a, dt_s)
        if beta == 0.0:
            break
        v_k = beta * v_k
        q_k = q_k + v_k * dt_s
        rows.append(q_k.copy())
    if not rows:
        return np.empty((0, 6))
    return np.stack(rows)


def braking_step(q: npt.ArrayLike, v: npt.ArrayLike, a_max: npt.ArrayLike, dt_s: float) -> Array:
    """(6,) the first command of :func:`braking_path` (``q`` itself when the arm is at rest or can stop within
    one period: the only case with acceleration limits off)."""
    q0 = np.asarray(q, dtype=np.float64)
    v0 = np.asarray(v, dtype=np.float64)
    beta = braking_factor(v0, np.asarray(a_max, dtype=np.float64), dt_s)
    return np.asarray(q0 + beta * v0 * dt_s) if beta > 0.0 else q0.copy()


def braking_distance(v: npt.ArrayLike, a_max: npt.ArrayLike, dt_s: float) -> tuple[Array, float]:
    """((6,) distance per joint [rad], time to rest [s]) of the synchronised stop from velocity ``v`` [rad/s]."""
    path = braking_path(np.zeros(6), v, a_max, dt_s)
    if path.shape[0] == 0:
        return np.zeros(6), 0.0
    return np.abs(path[-1]), float(path.shape[0] * dt_s)


def stopping_speed(distance: npt.ArrayLike, a_max: npt.ArrayLike, dt_s: float) -> Array:
    """(6,) the largest speed [rad/s] per joint from which it can still stop within ``distance`` (6,) [rad]
    when it moves ``v·dt`` this period and then slows by ``a_max·dt`` per period (the braking law above).

    In units of ``a·dt`` (speed) and ``a·dt²`` (distance), m = v/(a·dt), D = d/(a·dt²): the stop covers
    ``S(m) = m + Σ_{i=1}^{⌊m⌋} (m − i) = m(k+1) − k(k+1)/2`` with k = ⌊m⌋, increasing in m; the largest m with
    S(m) ≤ D is ``(D + k(k+1)/2)/(k+1)`` for the k that keeps it in [k, k+1) (near the continuous
    ``(√(1 + 8D) − 1)/2``). Infinite a_max gives an infinite speed (no stopping constraint)."""
    d = np.maximum(np.asarray(distance, dtype=np.float64), 0.0)
    a = np.broadcast_to(np.asarray(a_max, dtype=np.float64), d.shape)
    finite = np.isfinite(a)
    a_f = np.where(finite, a, 1.0)
    D = d / (a_f * dt_s * dt_s)
    k0 = np.floor(0.5 * (np.sqrt(1.0 + 8.0 * D) - 1.0))
    best = np.zeros_like(D)
    for dk in (-1.0, 0.0, 1.0):
        k = np.maximum(k0 + dk, 0.0)
        m = (D + 0.5 * k * (k + 1.0)) / (k + 1.0)
        valid = (m >= k) & (m < k + 1.0 + 1e-12)
        best = np.where(valid, np.maximum(best, np.minimum(m, k + 1.0)), best)
    return np.asarray(np.where(finite, best * a_f * dt_s, np.inf), dtype=np.float64)


def segment_commands(
    q_from: npt.ArrayLike, q_to: npt.ArrayLike, v_max: npt.ArrayLike, a_max: npt.ArrayLike, dt_s: float
) -> Array:
    """(n, 6) commands [rad] along the straight joint line ``q_from → q_to`` (6,), from rest to rest: the
    fraction σ of the line moves at a speed u [1/s] that rises by at most ``A·dt`` per period, never above
    ``U`` nor above the speed from which it can still stop at the end (:func:`stopping_speed`), where
    ``U = min_j v_max,j/|Δ_j|``, ``A = min_j a_max,j/|Δ_j|``. Every joint then keeps its speed and acceleration
    limits, the arm stays on the line (a braking path from any command ends on it, before ``q_to``), and the
    last row is ``q_to`` exactly."""
    a0 = np.asarray(q_from, dtype=np.float64)
    b = np.asarray(q_to, dtype=np.float64)
    delta = b - a0
    span = np.abs(delta)
    if not span.any():
        return np.empty((0, 6))
    moving = span > 0.0
    U = float(np.min(np.asarray(v_max, dtype=np.float64)[moving] / span[moving]))
    A = float(np.min(np.asarray(a_max, dtype=np.float64)[moving] / span[moving]))
    rows: list[Array] = []
    sigma, u = 0.0, 0.0
    for _ in range(MAX_BRAKING_STEPS):
        u_next = min(U, u + A * dt_s, float(stopping_speed(np.array([1.0 - sigma]), np.array([A]), dt_s)[0]))
        if sigma + u_next * dt_s >= 1.0 - 1e-12:
            rows.append(b.copy())
            break
        sigma += u_next * dt_s
        u = u_next
        rows.append(a0 + sigma * delta)
    return np.stack(rows)


def accel_limited_step(
    q_last: npt.ArrayLike,
    v_last: npt.ArrayLike,
    q_reference: npt.ArrayLike,
    q_goal: npt.ArrayLike | None,
    v_max: npt.ArrayLike,
    a_max: npt.ArrayLike,
    dt_s: float,
) -> Array:
    """(6,) the next command [rad] of an arm in free joint motion, chasing ``q_reference`` (6,) [rad] (the
    speed-limited command the arm would get without acceleration limits, e.g. a :func:`joint_step` or a planned
    path's next command) and stopping at ``q_goal`` (6,) [rad] (where the motion ends; None: no stopping
    rule, for a reference that keeps moving).

    Per joint: the reference's velocity ``(q_reference − q_last)/dt``, capped at ``v_max`` and at the speed
    from which the joint can still stop at the goal (:func:`stopping_speed`), then moved at most ``a_max·dt``
    from ``v_last`` (6,) [rad/s]. A joint that would pass its goal within the period lands on it when it may
    stop there."""
    q0 = np.asarray(q_last, dtype=np.float64)
    v0 = np.asarray(v_last, dtype=np.float64)
    v_lim = np.asarray(v_max, dtype=np.float64)
    a = np.asarray(a_max, dtype=np.float64)
    v_ref = np.clip((np.asarray(q_reference, dtype=np.float64) - q0) / dt_s, -v_lim, v_lim)
    dv = a * dt_s
    if q_goal is None:
        return np.asarray(q0 + np.clip(np.clip(v_ref, v0 - dv, v0 + dv), -v_lim, v_lim) * dt_s)
    goal = np.asarray(q_goal, dtype=np.float64)
    to_goal = goal - q0
    towards = np.sign(v_ref) == np.sign(to_goal)
    v_stop = stopping_speed(np.abs(to_goal), a, dt_s)
    v_ref = np.where(towards, np.clip(v_ref, -v_stop, v_stop), v_ref)
    v_new = np.clip(v_ref, v0 - dv, v0 + dv)
    v_new = np.clip(v_new, -v_lim, v_lim)
    q_new = q0 + v_new * dt_s
    # a joint that arrives this period: on the goal exactly when that speed change is allowed
    lands = (np.abs(to_goal) <= np.abs(v_new) * dt_s + 1e-12) & (np.abs(to_goal / dt_s - v0) <= dv + 1e-12)
    return np.asarray(np.where(lands & towards | (to_goal == 0.0) & (np.abs(v0) <= dv), goal, q_new))


def within_acceleration_limits(
    v_last: npt.ArrayLike,
    q_last: npt.ArrayLike,
    q_new: npt.ArrayLike,
    a_max: npt.ArrayLike,
    dt_s: float,
    *,
    tolerance_rad_s: float = 1e-6,
) -> bool:
    """True when the command ``q_new`` after ``q_last`` changes no joint's velocity from ``v_last`` (6,)
    [rad/s] by more than ``a_max·dt + tolerance``."""
    v_new = (np.asarray(q_new, dtype=np.float64) - np.asarray(q_last, dtype=np.float64)) / dt_s
    dv = np.abs(v_new - np.asarray(v_last, dtype=np.float64))
    return bool(np.all(dv <= np.asarray(a_max, dtype=np.float64) * dt_s + tolerance_rad_s))


def default_accelerations(v_nominal: npt.ArrayLike, time_to_speed_s: float) -> Array:
    """(6,) a_max [rad/s²] = nominal speed / time to reach it (the cell's default, see ``RobotConfig``)."""
    if not (math.isfinite(time_to_speed_s) and time_to_speed_s > 0.0):
        raise ValueError(f"time_to_speed_s must be positive [s], got {time_to_speed_s}")
    return np.asarray(np.asarray(v_nominal, dtype=np.float64) / time_to_speed_s, dtype=np.float64)


def coupled_braking_paths(q: list[Array], v: list[Array], a_max: list[Array], dt_s: float) -> list[Array]:
    """(n, 6) per arm: the synchronised stop of several arms that brake together (two arms on one object):
    every period each arm's velocity is scaled by the same β, the largest of the arms' own
    :func:`braking_factor` (the arm slowest to stop sets the pace; every arm's speed change stays within its
    a_max). One arm alone: :func:`braking_path`. All rows of one stop, the last at rest for every arm."""
    q_k = [np.asarray(x, dtype=np.float64).copy() for x in q]
    v_k = [np.asarray(x, dtype=np.float64).copy() for x in v]
    a = [np.asarray(x, dtype=np.float64) for x in a_max]
    rows: list[list[Array]] = [[] for _ in q_k]
    for _ in range(MAX_BRAKING_STEPS):
        beta = max(braking_factor(v_i, a_i, dt_s) for v_i, a_i in zip(v_k, a, strict=True))
        if beta == 0.0:
            break
        for i in range(len(q_k)):
            v_k[i] = beta * v_k[i]
            q_k[i] = q_k[i] + v_k[i] * dt_s
            rows[i].append(q_k[i].copy())
    return [np.stack(r) if r else np.empty((0, 6)) for r in rows]
