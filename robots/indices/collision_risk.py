"""§III-D, Eqs. (9)–(10): predicted impact time, availability and collision risk; transfer-time estimate.

:func:`link_impact_times` and :func:`transfer_times` (the evaluator's, every cycle) are compiled kernels
(robots.compiled) after their checks; :func:`availability_of` and :func:`collision_risk_of` are plain floats
(a handful of values a cycle). These are the service's forms; the numpy references their tests compare with
(``availability``, ``collision_risk``, ``impact_time``, ``estimate_transfer_time``, ``transfer_time``) are in
``tests/reference/collision_risk_reference.py``.

Inputs are link distances [m] already reduced by the safety margin (``CollisionScene.link_distances``
minus ``collision.safety_distance``), for a robot's configuration now (``d_act``, active: measured;
candidate: holding the object at its grasp) and at the next predicted point (``d_next``,
``q_next = IK(p_1)``), one column per link.

- ``v_appro,j = (d_act,j − d_next,j)/T_s``; ``t'_imp,j = d_act,j / v_appro,j`` if ``v_appro,j > 0``
  else T_max, capped at T_max; ``d_act,j ≤ 0`` (contact or inside the margin) gives 0.
  ``t'_imp,R = min_j t'_imp,j``.
- Eq. (9) ``Av_i = 1 − t_transf,i / t'_imp,Rsel``; the active robot needs no transfer (Av = 1).
- Eq. (10) ``CR_i = t'_imp,Ri / max_j t'_imp,Rj`` ∈ [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from config.schema import CollisionConfig, GripperConfig
from robots.compiled import kernel, register_warm_up
from robots.indices.index_errors import IndexInputError
from robots.kernel_arrays import as_kernel_array

Array = npt.NDArray[np.float64]


def _finite(name: str, a: npt.ArrayLike) -> Array:
    x = np.asarray(a, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise IndexInputError(name, "contains NaN or inf")
    return x


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise IndexInputError(name, f"must be > 0, got {value}")


def link_impact_times(d_act: npt.ArrayLike, d_next: npt.ArrayLike, *, T_s: float, T_max: float) -> Array:
    """t'_imp,j (…, n_links) [s] of every link, in [0, T_max].

    Args:
        d_act: (…, n_links) distances now, minus the safety margin [m] (may be ≤ 0: contact).
        d_next: (…, n_links) distances at the next predicted point, minus the margin [m].
        T_s: selection period [s].
        T_max: impact time when nothing approaches [s].
    """
    a = _finite("d_act", d_act)
    b = _finite("d_next", d_next)
    if a.shape != b.shape:
        raise IndexInputError("d_next", f"shape {b.shape} differs from d_act {a.shape}")
    _positive("T_s", T_s)
    _positive("T_max", T_max)
    return _link_impact_kernel(
        as_kernel_array(a).ravel(), as_kernel_array(b).ravel(), float(T_s), float(T_max)
    ).reshape(a.shape)


@kernel
def _link_impact_kernel(a: Array, b: Array, T_s: float, T_max: float) -> Array:
    """:func:`link_impact_times` of flat d_act, d_next (n,) [m]: v = (d_act − d_next)/T_s, t = d_act/v when
    v > 0 else T_max, capped at T_max; 0 where d_act ≤ 0."""
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        v_appro = (a[i] - b[i]) / T_s  # [m/s], > 0 when approaching
        t = a[i] / v_appro if v_appro > 0.0 else T_max
        out[i] = 0.0 if a[i] <= 0.0 else min(t, T_max)
    return out


def collision_risk_of(t_imp: Sequence[float], top: float) -> list[float]:
    """Eq. (10) for one robot's candidates, plain floats: ``CR = t'_imp / top`` (0 when ``top`` is 0).

    Args:
        t_imp: the candidates' t'_imp [s] (finite, ≥ 0: :func:`link_impact_times`' values).
        top: ``max_j t'_imp,Rj`` over every robot's candidates [s], ≥ every ``t_imp``.

    The per-cycle evaluator's form of Eq. (10) (a handful of values, where a Python loop beats the numpy calls);
    the reference's ``collision_risk`` (tests/reference/) gives its numbers exactly.
    """
    if top > 0.0:
        return [t / top for t in t_imp]
    return [0.0 for _ in t_imp]


def availability_of(t_transf: Sequence[float], t_imp_selected: float, *, is_active: bool) -> list[float]:
    """Eq. (9) for one robot's candidates, plain floats, as the reference's ``availability`` (tests/reference/)
    with ``is_active`` for all of them, except that a grasp without a finite t_transf (its approach cannot be
    solved) gets −1.

    Args:
        t_transf: the candidates' transfer times [s] (≥ 0, or inf).
        t_imp_selected: t'_imp of the robot executing the task [s], finite, ≥ 0.
        is_active: the robot executing the task (Av = 1 where t_transf is finite).

    Values are clipped below at −1 (JSON-safe). The per-cycle evaluator's form.
    """
    out = []
    for t in t_transf:
        if not math.isfinite(t):
            out.append(-1.0)
        elif is_active:
            out.append(1.0)
        elif t_imp_selected > 0.0:
            out.append(max(1.0 - t / t_imp_selected, -1.0))
        else:
            out.append(-1.0 if t > 0.0 else 1.0)
    return out


def transfer_times(
    q_from: Array,
    q_pregrasp: Array,
    q_grasp: Array,
    v_max: Array,
    *,
    collision: CollisionConfig,
    gripper: GripperConfig,
) -> Array:
    """t_transf [s] of C candidate grasps at once, (C,): the paper's constant ``collision.t_transf_s`` if set,
    else the estimate of :func:`_transfer_kernel`; the caller validated the inputs.

    Args:
        q_from: (6,) the incoming robot's joints now [rad]; q_pregrasp, q_grasp: (C, 6) finite [rad].
        v_max: (6,) speed limits > 0 [rad/s].
    """
    C = q_pregrasp.shape[0]
    if collision.t_transf_s is not None:
        return np.full(C, float(collision.t_transf_s))
    fixed = (gripper.close_time_s, gripper.open_time_s, collision.t_transf_overhead_s)
    return _transfer_kernel(
        as_kernel_array(q_from),
        as_kernel_array(q_pregrasp),
        as_kernel_array(q_grasp),
        as_kernel_array(v_max),
        fixed,
    )


@kernel
def _transfer_kernel(
    q_from: Array, q_pre: Array, q_grasp: Array, v_max: Array, fixed: tuple[float, float, float]
) -> Array:
    """t_transf [s] of C incoming candidates (beyond the paper's hand-set constant, §III-D): two
    joint-interpolated segments (now → pre-grasp → grasp), each as long as its slowest joint at the speed
    limits, no acceleration phase, ``max_j |Δq_j|/v_max,j`` of both + the fixed times (the incoming gripper's
    close, the outgoing one's open, an overhead for settling and confirmation), added in that order."""
    C, n = q_pre.shape
    out = np.empty(C)
    for c in range(C):
        approach = -np.inf
        grasp = -np.inf
        for j in range(n):
            approach = max(approach, abs(q_pre[c, j] - q_from[j]) / v_max[j])
            grasp = max(grasp, abs(q_grasp[c, j] - q_pre[c, j]) / v_max[j])
        out[c] = approach + grasp + fixed[0] + fixed[1] + fixed[2]
    return out


def _warm_up() -> None:
    link_impact_times(np.ones((2, 3)), np.zeros((2, 3)), T_s=0.144, T_max=5.0)
    _transfer_kernel(np.zeros(6), np.ones((2, 6)), np.zeros((2, 6)), np.ones(6), (0.1, 0.1, 0.1))


register_warm_up(_warm_up)
