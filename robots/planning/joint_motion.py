"""Speed-limited joint stepping: the only way a joint command moves (§G, timing of §V).

Every communication period T_c the service streams one joint command per arm. A command moves at most
``v_max·T_c`` per joint from the previous one, and all joints are synchronised: they scale by the same
fraction, so the commanded path is the straight joint-space line from start to goal, travelled at the speed
of the slowest-to-arrive joint.

    Δ = q_goal − q_from
    s = min(1, min_j v_max_j·T_c / |Δ_j|)          (the fraction of Δ reachable in one period)
    q_next = q_from + s·Δ

``joint_path_time`` is the time that line takes at the speed limits, ``max_j |Δ_j| / v_max_j`` [s]; the
evaluator's transfer time estimate (Eq. (9), "go beyond") and the handover use it.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


def _check_speeds(v_max: Array) -> None:
    if not np.all(np.isfinite(v_max)) or np.any(v_max <= 0.0):
        raise ValueError(f"v_max must be finite and positive [rad/s], got {v_max}")


def joint_step(q_from: npt.ArrayLike, q_goal: npt.ArrayLike, v_max: npt.ArrayLike, dt_s: float) -> Array:
    """One synchronised, speed-limited step from ``q_from`` toward ``q_goal``.

    Args:
        q_from: (..., 6) the last command [rad].
        q_goal: (..., 6) where the arm should go [rad].
        v_max: (6,) joint speed limits [rad/s].
        dt_s: the period T_c [s].

    Returns:
        (..., 6) the next command [rad]: ``q_goal`` itself when it is within one period's reach, otherwise the
        point on the straight joint line that the limiting joint reaches at full speed. No joint moves more
        than ``v_max_j·dt_s``.
    """
    q0 = np.asarray(q_from, dtype=np.float64)
    q1 = np.asarray(q_goal, dtype=np.float64)
    v = np.asarray(v_max, dtype=np.float64)
    _check_speeds(v)
    if not dt_s > 0.0:
        raise ValueError(f"dt_s must be positive [s], got {dt_s}")
    delta = q1 - q0
    reach = v * dt_s
    # s = min(1, min_j reach_j / |Δ_j|), written so that Δ_j = 0 never divides
    ratio = np.max(np.abs(delta) / reach, axis=-1, keepdims=True)
    scale = np.where(ratio > 1.0, 1.0 / np.maximum(ratio, 1.0), 1.0)
    q_next = np.where(ratio > 1.0, q0 + scale * delta, q1)
    # rounding in q0 + s·Δ may overshoot the limit by an ulp: clip each joint to its reach exactly
    return np.asarray(np.clip(q_next, q0 - reach, q0 + reach), dtype=np.float64)


def joint_path_time(q_from: npt.ArrayLike, q_goal: npt.ArrayLike, v_max: npt.ArrayLike) -> Array | float:
    """Time [s] of the straight, synchronised joint line at the speed limits: ``max_j |Δ_j| / v_max_j``.

    Args:
        q_from, q_goal: (..., 6) [rad].
        v_max: (6,) [rad/s].

    Returns:
        A float for (6,) inputs, an array (...,) for batched ones. Continuous motion; the number of
        streamed periods is ``ceil(time / T_c)`` (see :func:`joint_path_steps`).
    """
    q0 = np.asarray(q_from, dtype=np.float64)
    q1 = np.asarray(q_goal, dtype=np.float64)
    v = np.asarray(v_max, dtype=np.float64)
    _check_speeds(v)
    t = np.max(np.abs(q1 - q0) / v, axis=-1)
    return float(t) if np.ndim(t) == 0 else np.asarray(t, dtype=np.float64)


def joint_path_steps(q_from: npt.ArrayLike, q_goal: npt.ArrayLike, v_max: npt.ArrayLike, dt_s: float) -> int:
    """Number of :func:`joint_step` calls that bring a single (6,) command from ``q_from`` to ``q_goal``."""
    t = joint_path_time(q_from, q_goal, v_max)
    # a hair of slack so that an exact multiple of v·T_c does not count one step too many
    return int(np.ceil(float(t) / dt_s - 1e-9))


def within_speed_limits(
    q_from: npt.ArrayLike,
    q_to: npt.ArrayLike,
    v_max: npt.ArrayLike,
    dt_s: float,
    *,
    tolerance_rad: float = 1e-9,
) -> bool:
    """True when every joint moves at most ``v_max_j·dt_s + tolerance_rad`` from ``q_from`` to ``q_to``."""
    delta = np.abs(np.asarray(q_to, dtype=np.float64) - np.asarray(q_from, dtype=np.float64))
    return bool(np.all(delta <= np.asarray(v_max, dtype=np.float64) * dt_s + tolerance_rad))
