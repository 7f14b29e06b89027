"""The forms of Eqs. (9)–(10) and of t_transf the service does not run, kept as references for the tests.

The service runs :func:`robots.indices.collision_risk.link_impact_times`, ``availability_of``,
``collision_risk_of`` and ``transfer_times`` (the evaluator's per-cycle forms: compiled kernels or plain
floats). Here the same equations in numpy, over arrays (:func:`availability`, :func:`collision_risk`,
:func:`impact_time`) and one candidate at a time (:func:`estimate_transfer_time`, :func:`transfer_time`),
which their tests compare the service's forms with. Moved here from ``robots/indices/collision_risk.py``
(issue 14): the production package keeps one form per equation.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from config.schema import CollisionConfig, GripperConfig
from robots.indices.collision_risk import link_impact_times
from robots.indices.index_errors import IndexInputError

Array = npt.NDArray[np.float64]


def _finite(name: str, a: npt.ArrayLike) -> Array:
    x = np.asarray(a, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise IndexInputError(name, "contains NaN or inf")
    return x


def impact_time(d_act: npt.ArrayLike, d_next: npt.ArrayLike, *, T_s: float, T_max: float) -> Array:
    """t'_imp,R = min over links of :func:`link_impact_times`, shape (…,) [s]; T_max with no links."""
    t = link_impact_times(d_act, d_next, T_s=T_s, T_max=T_max)
    if t.shape[-1] == 0:
        return np.full(t.shape[:-1], float(T_max))
    return np.min(t, axis=-1)


def availability(
    t_transf: npt.ArrayLike, t_imp_selected: float, *, is_active: npt.ArrayLike | None = None
) -> Array:
    """Eq. (9): ``Av_i = 1 − t_transf,i / t'_imp,Rsel`` (…,); < 0: cannot take the task over in time.

    Args:
        t_transf: (…,) transfer time of each robot [s] (≥ 0).
        t_imp_selected: t'_imp of the robot executing the task [s] (T_max when no robot is active).
        is_active: (…,) bool, the robot executing the task: Av = 1 (it needs no transfer).

    Av is clipped below at −1 (any Av < 0 discards the robot; −1 rather than −∞ keeps results JSON-safe):
    if the active robot is already at contact (t'_imp,Rsel = 0), every robot that needs a transfer gets −1.
    """
    t = _finite("t_transf", t_transf)
    if np.any(t < 0.0):
        raise IndexInputError("t_transf", "transfer times must be ≥ 0")
    if not (math.isfinite(t_imp_selected) and t_imp_selected >= 0.0):
        raise IndexInputError("t_imp_selected", f"must be finite and ≥ 0, got {t_imp_selected}")
    if t_imp_selected > 0.0:
        with np.errstate(over="ignore"):  # a subnormal t'_imp: −inf, clipped to −1
            av = np.maximum(1.0 - t / t_imp_selected, -1.0)
    else:
        av = np.where(t > 0.0, -1.0, 1.0)
    if is_active is not None:
        av = np.where(np.asarray(is_active, dtype=bool), 1.0, av)
    return np.asarray(av, dtype=np.float64)


def collision_risk(t_imp: npt.ArrayLike) -> Array:
    """Eq. (10): ``CR_i = t'_imp,Ri / max_j t'_imp,Rj`` over the robots (last axis), in [0, 1].

    All impact times zero (every robot at contact) gives CR = 0 for all.
    """
    t = _finite("t_imp", t_imp)
    if t.ndim == 0:
        raise IndexInputError("t_imp", "expected (..., n_robots)")
    if np.any(t < 0.0):
        raise IndexInputError("t_imp", "impact times must be ≥ 0")
    top = np.max(t, axis=-1, keepdims=True) if t.shape[-1] else np.zeros((*t.shape[:-1], 1))
    return np.where(top > 0.0, t / np.where(top > 0.0, top, 1.0), 0.0)


def estimate_transfer_time(
    q_from: npt.ArrayLike,
    q_pregrasp: npt.ArrayLike,
    q_grasp: npt.ArrayLike,
    v_max: npt.ArrayLike,
    *,
    gripper_close_s: float,
    gripper_open_s: float,
    overhead_s: float,
) -> float:
    """t_transf [s] of an incoming robot (beyond the paper's hand-set constant, §III-D).

    ``max_j |q_pregrasp − q_from|_j / v_max,j + max_j |q_grasp − q_pregrasp|_j / v_max,j`` (two
    joint-interpolated segments, each as long as its slowest joint at the speed limits, no acceleration
    phase) + the incoming gripper's close + the outgoing gripper's open + an overhead (settling,
    confirmation).

    Args:
        q_from, q_pregrasp, q_grasp: (6,) joints [rad] now, at the pre-grasp and at the grasp.
        v_max: (6,) joint speed limits [rad/s] (already scaled by the robot's ``speed_scale``).
    """
    qs = [_finite(n, a) for n, a in (("q_from", q_from), ("q_pregrasp", q_pregrasp), ("q_grasp", q_grasp))]
    v = _finite("v_max", v_max)
    for name, a in (("q_from", qs[0]), ("q_pregrasp", qs[1]), ("q_grasp", qs[2]), ("v_max", v)):
        if a.shape != (6,):
            raise IndexInputError(name, f"expected shape (6,), got {a.shape}")
    if np.any(v <= 0.0):
        raise IndexInputError("v_max", f"speed limits must be > 0, got {v}")
    for name, value in (
        ("gripper_close_s", gripper_close_s),
        ("gripper_open_s", gripper_open_s),
        ("overhead_s", overhead_s),
    ):
        if not (math.isfinite(value) and value >= 0.0):
            raise IndexInputError(name, f"must be finite and ≥ 0, got {value}")
    approach = float(np.max(np.abs(qs[1] - qs[0]) / v))
    grasp = float(np.max(np.abs(qs[2] - qs[1]) / v))
    return approach + grasp + gripper_close_s + gripper_open_s + overhead_s


def transfer_time(
    q_from: npt.ArrayLike,
    q_pregrasp: npt.ArrayLike,
    q_grasp: npt.ArrayLike,
    v_max: npt.ArrayLike,
    *,
    collision: CollisionConfig,
    gripper: GripperConfig,
) -> float:
    """t_transf [s] as configured: the paper's constant ``collision.t_transf_s`` if set, else the estimate."""
    if collision.t_transf_s is not None:
        return float(collision.t_transf_s)
    return estimate_transfer_time(
        q_from,
        q_pregrasp,
        q_grasp,
        v_max,
        gripper_close_s=gripper.close_time_s,
        gripper_open_s=gripper.open_time_s,
        overhead_s=collision.t_transf_overhead_s,
    )
