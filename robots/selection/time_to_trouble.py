"""Look-ahead: how long an arm can keep (or take) the object along the operator's extrapolated motion.

Beyond the paper. Its indices look k·T_s ahead (0.72 s), a handover takes longer, and t'_imp (Eq. 9) only sees
approaching obstacles. So for the robot executing the task this module finds the **time to trouble**, and for
every candidate grasp of another robot the **time its grasp window closes**: along the extrapolated object poses
(:mod:`robots.prediction.motion_extrapolation`), the first time at which the arm, holding the object with that
grasp,

- has no IK solution within its joint limits (*unreachable*), or
- can only continue on another IK branch or faster than its joint speed limits (*joint limit*: the branch it is
  on ends at a limit, e.g. J6 at −3.1 rad while the cube keeps turning; a wrist flip is not a way through), or
- gets closer to a singularity than the dexterity guard allows: σ_min of the object Jacobian, rotation rows
  scaled by L (§III-C), below ``sigma_threshold`` (*singularity*).

The arm is followed pose by pose from ``q_start`` (the active arm: its measured joints; a candidate: its IK at
the object's pose now, on the branch its approach reaches), always on the continuous branch: the solution
nearest the previous one in time-to-move ``max_j |Δq_j| / v_max,j``, accepted only if that move fits in the time
between the two poses. Obstacles and the camera's line of sight stay with t'_imp and CR (Eqs. 9–10).

The selection (:func:`robots.selection.decision_function.select_robot`) starts a handover when the active arm's
time to trouble falls below a candidate's t_transf plus a margin, and picks the candidate whose window lasts
longest; the evaluator slows the operator down when even that is too short (``operator_speed_scale``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up
from robots.kernel_arrays import as_kernel_array, as_kernel_bools

if TYPE_CHECKING:
    from robots.kinematics.arm_model import ArmModel

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

SPEED_SLACK = 1.05
"""A move between two look-ahead poses may need up to this times their time apart at v_max (the samples are
coarse; a real branch end needs far more, a flip of J4/J6 several times more)."""


@dataclass(frozen=True)
class TroubleForecast:
    """When an arm holding the object with one grasp meets trouble along the extrapolated motion."""

    time_s: float
    """Time from now to the first trouble [s]; ``inf`` when none within the look-ahead horizon."""
    reason: str | None
    """``"unreachable"``, ``"joint limit J<n>"`` or ``"singularity"``; None with ``time_s = inf``."""

    @property
    def clear(self) -> bool:
        return math.isinf(self.time_s)


NO_TROUBLE = TroubleForecast(math.inf, None)


def time_to_trouble(
    arm: ArmModel,
    T_tool_object: npt.ArrayLike,
    q_start: npt.ArrayLike,
    T_world_objects: npt.ArrayLike,
    times_s: npt.ArrayLike,
    *,
    sigma_threshold: float,
    characteristic_length_m: float,
) -> list[TroubleForecast]:
    """The first trouble (see module) of ``arm`` holding the object with each of G grasps.

    Args:
        T_tool_object: (G, 4, 4) the grasps' object-in-tool poses.
        q_start: (G, 6) the joints each grasp starts from [rad] (finite, within limits).
        T_world_objects: (n, 4, 4) the object's extrapolated poses (rigid: built by the caller).
        times_s: (n,) their times from now [s], increasing, > 0.
        sigma_threshold: σ_threshold of the dexterity guard [m/s per rad/s] (``DexterityConfig``).
        characteristic_length_m: L, the rotation rows' scale [m] (``DexterityConfig``).

    Returns:
        One forecast per grasp.
    """
    T = np.asarray(T_world_objects, dtype=np.float64)
    t = as_kernel_array(np.asarray(times_s, dtype=np.float64))
    T_to = np.asarray(T_tool_object, dtype=np.float64)
    q0 = as_kernel_array(np.asarray(q_start, dtype=np.float64))
    G, n = T_to.shape[0], t.shape[0]
    if n == 0 or G == 0:
        return [NO_TROUBLE] * G
    # one IK pass over every (grasp, pose) pair, grasp-major
    sol = arm.ik_all(
        np.broadcast_to(T, (G, n, 4, 4)).reshape(G * n, 4, 4),
        np.repeat(T_to, n, axis=0),
        validate=False,
    )
    fail, joint, Q = _follow_branch_kernel(
        as_kernel_array(sol.q.reshape(G, n, 8, 6)),
        as_kernel_bools(sol.valid.reshape(G, n, 8)),
        q0,
        as_kernel_array(arm.v_max),
        t,
        SPEED_SLACK,
    )
    # σ_min along each followed prefix (rows v then ω, rotation rows scaled by L, §III-C)
    J = np.array(arm.object_jacobians(Q.reshape(G * n, 6), np.repeat(T_to, n, axis=0)), dtype=np.float64)
    J[:, 3:, :] *= characteristic_length_m
    # σ_min² is the smallest eigenvalue of J·Jᵀ (6×6, symmetric): eigvalsh costs half the batched SVD
    sigma_min = np.sqrt(np.maximum(np.linalg.eigvalsh(J @ J.transpose(0, 2, 1))[:, 0], 0.0)).reshape(G, n)
    out: list[TroubleForecast] = []
    for g in range(G):
        k = int(fail[g])
        low = np.flatnonzero(sigma_min[g, :k] < sigma_threshold)
        if low.size:
            out.append(TroubleForecast(float(t[int(low[0])]), "singularity"))
        elif k < n:
            j = int(joint[g])
            out.append(TroubleForecast(float(t[k]), "unreachable" if j < 0 else f"joint limit J{j + 1}"))
        else:
            out.append(NO_TROUBLE)
    return out


@kernel
def _follow_branch_kernel(
    q_sol: Array, valid: BoolArray, q_start: Array, v_max: Array, times: Array, slack: float
) -> tuple[IntArray, IntArray, Array]:
    """Follow each grasp's continuous IK branch (see module).

    q_sol (G, n, 8, 6), valid (G, n, 8): every branch per pose; q_start (G, 6); times (n,).
    Returns the first failing pose index per grasp (n: none), the joint that could not follow (−1: no
    solution at all), and the followed joints (G, n, 6) (the last good one repeated after a failure)."""
    G, n = q_sol.shape[0], q_sol.shape[1]
    fail = np.full(G, n, dtype=np.int64)
    joint = np.full(G, -1, dtype=np.int64)
    Q = np.empty((G, n, 6))
    for g in range(G):
        q_prev = q_start[g].copy()
        t_prev = 0.0
        for i in range(n):
            if fail[g] < n:
                Q[g, i] = q_prev
                continue
            best = np.inf
            best_b = -1
            for b in range(8):
                if not valid[g, i, b]:
                    continue
                need = 0.0
                for j in range(6):
                    need = max(need, abs(q_sol[g, i, b, j] - q_prev[j]) / v_max[j])
                if need < best:
                    best, best_b = need, b
            if best_b < 0:
                fail[g] = i
                Q[g, i] = q_prev
                continue
            if best > slack * (times[i] - t_prev):
                fail[g] = i
                worst = 0.0
                for j in range(6):
                    m = abs(q_sol[g, i, best_b, j] - q_prev[j]) / v_max[j]
                    if m > worst:
                        worst, joint[g] = m, j
                Q[g, i] = q_prev
                continue
            for j in range(6):
                q_prev[j] = q_sol[g, i, best_b, j]
            Q[g, i] = q_prev
            t_prev = times[i]
    return fail, joint, Q


def _warm_up() -> None:
    q = np.zeros((1, 2, 8, 6))
    v = np.zeros((1, 2, 8), dtype=np.bool_)
    _follow_branch_kernel(q, v, np.zeros((1, 6)), np.ones(6), np.array([0.1, 0.2]), SPEED_SLACK)


register_warm_up(_warm_up)


__all__ = ["NO_TROUBLE", "TroubleForecast", "time_to_trouble"]
