"""The JOINT_TRAJ_PT ``velocity`` that makes a point-to-point ``movej`` keep pace with the comm period.

staubli_val3_driver runs each point as a VAL3 ``movej`` at ``velocity·100 %`` of the nominal joint speeds, all
joints arriving together, so a move of Δq at fraction f takes ``T(f) = maxᵢ |Δqᵢ| / (f · v_nomᵢ)``. The
smallest f with ``T(f) ≤ T_c`` is

    f* = maxᵢ |Δqᵢ| / (v_nomᵢ · T_c)

clamped to ``[f_min, f_max]``: ``f_min > 0`` because the driver refuses velocity ≤ 0, and ``f_max`` ≤ 1 keeps
every joint under its allowed speed (joint i never moves faster than f · v_nomᵢ, so ``f_max = minᵢ v_maxᵢ /
v_nomᵢ`` honours a reduced ``v_max``). A clamped move takes longer than T_c; the backend paces on ``T``.
The fraction is a float32 on the wire: where the nearest float32 would exceed f_max, the largest float32 below
f_max is sent instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class PointSpeed:
    """The speed of one point-to-point move."""

    velocity: float
    """Fraction of the nominal joint speeds sent in JOINT_TRAJ_PT, in [f_min, f_max] (its float32 too)."""
    duration_s: float
    """Time the controller needs for the move at that fraction [s]."""


def velocity_fraction(
    q_from_rad: npt.ArrayLike,
    q_to_rad: npt.ArrayLike,
    *,
    v_nominal_rad_s: npt.ArrayLike,
    period_s: float,
    f_min: float = 0.01,
    f_max: float = 1.0,
) -> PointSpeed:
    """The fraction for a move q_from → q_to, each (6,) [rad], to finish within ``period_s`` [s]."""
    if not (0.0 < f_min <= f_max <= 1.0):
        raise ValueError(f"need 0 < f_min ≤ f_max ≤ 1, got {f_min}, {f_max}")
    if period_s <= 0.0:
        raise ValueError("period_s must be positive")
    dq = np.abs(np.asarray(q_to_rad, dtype=np.float64) - np.asarray(q_from_rad, dtype=np.float64))
    v_nom = np.asarray(v_nominal_rad_s, dtype=np.float64)
    f_star = float(np.max(dq / (v_nom * period_s)))  # f* = max_i |Δq_i| / (v_nom_i · T_c)
    f = min(max(f_star, f_min), f_max)
    # the wire carries a float32 (REAL): where the nearest one exceeds f_max, send the largest one below it
    if float(np.float32(f)) > f_max:
        f = float(np.nextafter(np.float32(f_max), np.float32(0.0)))
    duration = float(np.max(dq / (f * v_nom)))  # T(f) = max_i |Δq_i| / (f · v_nom_i)
    return PointSpeed(velocity=f, duration_s=duration)
