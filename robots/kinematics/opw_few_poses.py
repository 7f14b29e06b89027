"""The OPW closed-form IK of a FEW poses in plain Python floats: the batched solver's numbers, bit for bit.

Why: the 18 ms command tick solves one pose two or three times (the target's reach check, the controller's
tracking IK); the batched numpy solver (:mod:`robots.kinematics.opw_inverse_kinematics`) spends ~0.3 ms of
numpy overhead on a (1, …) array. This module runs the SAME formulas in the SAME order on Python floats:

- ``+ − × ÷`` and ``√`` are IEEE-754 correctly rounded, so a float and a numpy float64 element give the
  same bits;
- every transcendental function (``atan2``, ``sin``, ``cos``) is numpy's ufunc on a small array (one call
  per stage): numpy's ``arctan2`` differs from libm's ``math.atan2`` in the last bit on ~8 % of arguments
  (its SIMD kernel), and is the same for any array size or layout, so calling it keeps the results exact;
- the thresholds (shoulder/elbow clip slack, wrist singularity, FK residual, joint limits) are the batched
  module's constants, compared the same way.

Anything this module cannot decide with the batched path's certainty makes it return ``None`` and the
caller runs the batched path: an input that is not clearly valid (the batched checks then raise their own
errors, or accept), a non-finite value, and a near tie between two branches' weighted distances (numpy's
``@`` may round differently from a Python sum). So the fast path never changes a result: it only skips
numpy's per-call overhead.

Functions take row-major nested lists ``T[i][j]`` (``ndarray.tolist()``) of ``T_base_flange`` (4, 4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from robots.kinematics.opw_inverse_kinematics import (
    _CLIP_SLACK,
    _TWO_PI,
    RESIDUAL_TOLERANCE,
    ROTATION_TOLERANCE,
    WRIST_SINGULAR_SIN,
)
from robots.kinematics.opw_parameters import OpwParameters

__all__ = [
    "FEW_POSES_MAX",
    "NAN_JOINTS",
    "UNIT_WEIGHTS",
    "Branches",
    "clearly_flange_pose",
    "clearly_rigid",
    "is_finite",
    "nearest_branch",
    "real_branches",
    "residual_checked",
    "solve_pose",
    "within_limits",
]

FEW_POSES_MAX = 4
"""At most this many poses go through the scalar path: it costs ~75-100 µs per pose, the batched path ~330 µs
per call up to a few dozen poses (ArmModel.ik of random poses on the 2-core dev machine: n = 3 267 vs 331 µs,
n = 4 358 vs 438, n = 5 469 vs 367, n = 8 682 vs 346), so the crossover is between 4 and 5."""

_CLEAR = 0.5
"""A scalar input check passes "clearly" at ≤ this fraction of its tolerance; otherwise the batched check
decides (numpy's matmul / det round differently from a Python sum in the last bits)."""
_TIE_RELATIVE = 1e-9
"""Two branch distances within this relative gap are a near tie: numpy decides which is first."""

Nested = Sequence[Sequence[float]]
Branches = tuple[list[list[float]], list[bool]]
"""(q: 8 lists of 6 joints [rad], NaN where invalid; valid: 8 flags), in OpwSolutions' branch order."""

NAN_JOINTS = [math.nan] * 6
"""The joints of an invalid branch (shared, never mutated)."""
UNIT_WEIGHTS = [1.0] * 6
"""nearest_solution's default weights."""


def is_finite(T: Nested) -> bool:
    """Every entry of the nested pose is finite (False too when the sum overflows: the caller then defers)."""
    return math.isfinite(sum(map(sum, T)))


def clearly_rigid(T: Nested, tolerance: float) -> bool:
    """True when the (4, 4) pose is finite, max|RᵀR − I| and |det R − 1| and max|last row − [0,0,0,1]|
    are all ≤ half ``tolerance`` (ArmModel's rigid-pose check passes for certain); False: let it decide."""
    if not is_finite(T):
        return False
    tol = _CLEAR * tolerance
    if (
        abs(T[3][0]) > tol
        or abs(T[3][1]) > tol
        or abs(T[3][2]) > tol
        or abs(T[3][3] - 1.0) > tol
        or _gram_error(T) > tol
    ):
        return False
    return abs(_det3(T) - 1.0) <= tol


def clearly_flange_pose(T: Nested) -> bool:
    """True when the batched solver's input check (``_as_pose_batch``) accepts the (4, 4) pose for certain:
    finite, last row within 1e-12 of [0, 0, 0, 1] (the same comparison), rotation within half
    ROTATION_TOLERANCE of orthonormal with det clearly > 0."""
    if not is_finite(T):
        return False
    if max(abs(T[3][0]), abs(T[3][1]), abs(T[3][2]), abs(T[3][3] - 1.0)) > 1e-12:
        return False
    return _gram_error(T) <= _CLEAR * ROTATION_TOLERANCE and _det3(T) > _CLEAR


def _gram_error(T: Nested) -> float:
    """max |RᵀR − I| of the rotation block."""
    err = 0.0
    for i in range(3):
        for j in range(i, 3):
            dot = T[0][i] * T[0][j] + T[1][i] * T[1][j] + T[2][i] * T[2][j]
            err = max(err, abs(dot - (1.0 if i == j else 0.0)))
    return err


def _det3(T: Nested) -> float:
    return (
        T[0][0] * (T[1][1] * T[2][2] - T[1][2] * T[2][1])
        - T[0][1] * (T[1][0] * T[2][2] - T[1][2] * T[2][0])
        + T[0][2] * (T[1][0] * T[2][1] - T[1][1] * T[2][0])
    )


def _atan2(y: list[float], x: list[float]) -> list[float]:
    """numpy's arctan2 elementwise (the batched solver's bits), as floats."""
    out: list[float] = np.arctan2(y, x).tolist()
    return out


def _cos_sin(angles: list[float]) -> tuple[list[float], list[float]]:
    a = np.array(angles)
    c: list[float] = np.cos(a).tolist()
    s: list[float] = np.sin(a).tolist()
    return c, s


def _joints(theta: list[float], off: list[float], sgn: list[float]) -> list[float]:
    """Robot joints q = (θ + offset)·sign wrapped into [−π, π] as the batched ``_wrap_pi``:
    a − 2π·round(a / 2π) (round half to even); for |a| < 3 the rounding is 0 and a − 0.0 = a."""
    out = []
    for j in range(6):
        a = (theta[j] + off[j]) * sgn[j]
        out.append(a if -3.0 < a < 3.0 else a - _TWO_PI * round(a / _TWO_PI))
    return out


def _joints3(t1: float, t2: float, t3: float, off: list[float], sgn: list[float]) -> list[float]:
    """q1..q3 of :func:`_joints` (the same arithmetic)."""
    out = []
    for j, t in ((0, t1), (1, t2), (2, t3)):
        a = (t + off[j]) * sgn[j]
        out.append(a if -3.0 < a < 3.0 else a - _TWO_PI * round(a / _TWO_PI))
    return out


def _fits(q: list[float], lower: Sequence[float], upper: Sequence[float], slack: float = 1e-12) -> bool:
    """Each joint of q fits [lower − slack, upper + slack] as it is, − 2π or + 2π (:func:`within_limits`)."""
    for j, v in enumerate(q):
        lo = lower[j] - slack
        hi = upper[j] + slack
        if not (lo <= v <= hi or lo <= v - _TWO_PI <= hi or lo <= v + _TWO_PI <= hi):
            return False
    return True


def solve_pose(T: Nested, p: OpwParameters) -> Branches:
    """All 8 branches of one finite rigid ``T_base_flange`` (nested (4, 4) list): ``_solve_block``'s numbers.

    The derivation (and each line's formula) is the batched module's; this is the same arithmetic in the same
    order, branch k = wrist half·4 + arm branch (front φ+, front φ−, behind φ+, behind φ−).
    """
    q, real = real_branches(T, p)
    candidates = [b for b in range(8) if real[b]]
    return residual_checked((q, real), candidates, T, p)


def residual_checked(branches: Branches, candidates: list[int], T: Nested, p: OpwParameters) -> Branches:
    """``branches`` with only those of ``candidates`` whose FK is within RESIDUAL_TOLERANCE of T kept valid
    (the others NaN): the batched FK check, applied to the joints as :func:`real_branches` gave them."""
    q_in, _ = branches
    q: list[list[float]] = [NAN_JOINTS] * 8
    valid = [False] * 8
    for b, ok in zip(candidates, _residual_ok([q_in[b] for b in candidates], T, p), strict=True):
        if ok:
            q[b] = q_in[b]
            valid[b] = True
    return q, valid


def real_branches(
    T: Nested,
    p: OpwParameters,
    *,
    lower: Sequence[float] | None = None,
    upper: Sequence[float] | None = None,
) -> Branches:
    """The 8 branches of :func:`solve_pose` before the FK check: valid = the branch is real (shoulder and
    elbow within their clip slack), NaN where not.

    With joint limits lower, upper (6,) [rad], an arm branch whose q1..q3 fit them neither as they are nor
    shifted by ±2π (:func:`within_limits`, joint by joint) is dropped before its wrist is solved: it would be
    invalid after the limits anyway, so the survivors' numbers are unchanged."""
    k = math.hypot(p.a2, p.c3)
    psi3 = math.atan2(p.a2, p.c3)
    a1, b_off, c1_len, c2_len, c4_len = p.a1, p.b, p.c1, p.c2, p.c4
    r00, _, r02, px = T[0]
    r10, _, r12, py = T[1]
    r20, _, r22, pz = T[2]
    # wrist centre C = p − c4·R·ẑ
    cx = px - c4_len * r02
    cy = py - c4_len * r12
    cz = pz - c4_len * r22

    # θ1 = atan2(Cy, Cx) − atan2(b, s) (front) or atan2(Cy, Cx) + atan2(b, s) − π (behind)
    s_sq = cx * cx + cy * cy - b_off * b_off
    if not s_sq >= -_CLIP_SLACK:  # no shoulder solution: no branch at all
        return [NAN_JOINTS] * 8, [False] * 8
    s = math.sqrt(max(s_sq, 0.0))
    phi_c, beta = _atan2([cy, b_off], [cx, s])
    theta1_2 = (phi_c - beta, phi_c + beta - math.pi)

    # planar arm: cos φ = (X² + Z² − c2² − k²) / (2·c2·k), θ2 = atan2(X, Z) − atan2(k·sin φ, c2 + k·cos φ)
    xs = (s - a1, s - a1, -s - a1, -s - a1)
    Z = cz - c1_len
    kk = c2_len * c2_len + k * k
    den = 2.0 * c2_len * k
    arms: list[int] = []
    cos_phi: list[float] = []
    sin_phi: list[float] = []
    for a in range(4):
        X = xs[a]
        c = (X * X + Z * Z - kk) / den
        if abs(c) <= 1.0 + _CLIP_SLACK:
            c = min(max(c, -1.0), 1.0)
            sp = math.sqrt(1.0 - c * c)
            arms.append(a)
            cos_phi.append(c)
            sin_phi.append(-sp if a % 2 else sp)
    if not arms:
        return [NAN_JOINTS] * 8, [False] * 8
    m_arms = len(arms)
    at = _atan2(
        [*(xs[a] for a in arms), *(k * sp for sp in sin_phi), *sin_phi],
        [*(Z for _ in arms), *(c2_len + k * c for c in cos_phi), *cos_phi],
    )
    theta2 = [at[i] - at[m_arms + i] for i in range(m_arms)]
    theta3 = [at[2 * m_arms + i] - psi3 for i in range(m_arms)]
    off = [float(o) for o in p.offsets]
    sgn = [float(g) for g in p.sign_corrections]
    if lower is not None and upper is not None:
        keep = [
            i
            for i, a in enumerate(arms)
            if _fits(_joints3(theta1_2[a // 2], theta2[i], theta3[i], off, sgn), lower, upper)
        ]
        if len(keep) < m_arms:
            arms = [arms[i] for i in keep]
            theta2 = [theta2[i] for i in keep]
            theta3 = [theta3[i] for i in keep]
            m_arms = len(arms)
            if not arms:
                return [NAN_JOINTS] * 8, [False] * 8

    # wrist: M = (Rz(θ1)·Ry(θ23))ᵀ·R, only the entries needed
    cs, ss = _cos_sin([*theta1_2, *(theta2[i] + theta3[i] for i in range(m_arms))])
    m: list[tuple[float, float, float, float, float, float, float]] = []
    for i, a in enumerate(arms):
        c1, s1 = cs[a // 2], ss[a // 2]
        c23, s23 = cs[2 + i], ss[2 + i]
        u0 = c1 * r00 + s1 * r10
        m00, m10, m20 = c23 * u0 - s23 * r20, c1 * r10 - s1 * r00, s23 * u0 + c23 * r20
        u0 = c1 * r02 + s1 * r12
        m02, m12, m22 = c23 * u0 - s23 * r22, c1 * r12 - s1 * r02, s23 * u0 + c23 * r22
        m.append((m00, m10, m20, m02, m12, m22, math.sqrt(m02 * m02 + m12 * m12)))
    # θ4 = atan2(M12, M02), θ5 = atan2(s5, M22); θ6 from Rz(θ6) = Ry(θ5)ᵀ·Rz(θ4)ᵀ·M (after c4, s4)
    wrist = _atan2([mm[4] for mm in m] + [mm[6] for mm in m], [mm[3] for mm in m] + [mm[5] for mm in m])
    y6: list[float] = []
    x6: list[float] = []
    t4_flip: list[tuple[float, float]] = []
    for i in range(m_arms):
        m00, m10, m20, m02, m12, m22, s5 = m[i]
        if s5 >= WRIST_SINGULAR_SIN:
            c4, s4 = m02 / s5, m12 / s5
            t4_flip.append((wrist[i], math.pi))
        else:  # the wrist singularity: θ4 := 0, the whole rotation in θ6, both wrist branches alike
            c4, s4 = 1.0, 0.0
            t4_flip.append((0.0, 0.0))
        y6.append(c4 * m10 - s4 * m00)
        x6.append(m22 * (c4 * m00 + s4 * m10) - s5 * m20)
    theta6 = _atan2(y6, x6)

    # robot joints; wrist halves plain (θ4, θ5, θ6) and flipped (θ4 + flip, −θ5, θ6 + flip)
    q: list[list[float]] = [NAN_JOINTS] * 8
    real = [False] * 8
    for i, a in enumerate(arms):
        t1, t2, t3 = theta1_2[a // 2], theta2[i], theta3[i]
        t4, flip = t4_flip[i]
        t5, t6 = wrist[m_arms + i], theta6[i]
        q[a] = _joints([t1, t2, t3, t4, t5, t6], off, sgn)
        q[4 + a] = _joints([t1, t2, t3, t4 + flip, -t5, t6 + flip], off, sgn)
        real[a] = real[4 + a] = True
    return q, real


def _residual_ok(qs: list[list[float]], T: Nested, p: OpwParameters) -> list[bool]:
    """Per joint vector, whether its FK is within RESIDUAL_TOLERANCE of T: ``_residual_ok``'s arithmetic
    (``_flange_pose_entries`` written out: R = Rz(θ1)·Ry(θ23)·Rz(θ4)·Ry(θ5)·Rz(θ6), p the wrist centre plus
    c4·R·ẑ; squared differences summed in entry order)."""
    if not qs:
        return []
    off = [float(o) for o in p.offsets]
    sgn = [float(g) for g in p.sign_corrections]
    angles: list[float] = []
    for qb in qs:
        t = [qb[j] * sgn[j] - off[j] for j in range(6)]
        angles += [t[0], t[1], t[3], t[4], t[5], t[1] + t[2]]
    cs, ss = _cos_sin(angles)
    (T00, T01, T02, Tx), (T10, T11, T12, Ty), (T20, T21, T22, Tz) = T[0], T[1], T[2]
    a1, a2, b, c1_len, c2_len, c3_len, c4_len = p.a1, p.a2, p.b, p.c1, p.c2, p.c3, p.c4
    tol_sq = RESIDUAL_TOLERANCE**2
    out: list[bool] = []
    for i in range(0, 6 * len(qs), 6):
        c1, c2, c4, c5, c6, c23 = cs[i : i + 6]
        s1, s2, s4, s5, s6, s23 = ss[i : i + 6]
        # R_ce = Rz(θ4)·Ry(θ5)·Rz(θ6)
        c4c5 = c4 * c5
        s4c5 = s4 * c5
        e00, e01, e02 = c4c5 * c6 - s4 * s6, -c4c5 * s6 - s4 * c6, c4 * s5
        e10, e11, e12 = s4c5 * c6 + c4 * s6, -s4c5 * s6 + c4 * c6, s4 * s5
        e20, e21, e22 = -s5 * c6, s5 * s6, c5
        # R = Rz(θ1)·Ry(θ23)·R_ce: Ry mixes rows 0 and 2, then Rz mixes rows 0 and 1
        f0 = c23 * e00 + s23 * e20
        R20 = c23 * e20 - s23 * e00
        R00 = c1 * f0 - s1 * e10
        R10 = s1 * f0 + c1 * e10
        f0 = c23 * e01 + s23 * e21
        R21 = c23 * e21 - s23 * e01
        R01 = c1 * f0 - s1 * e11
        R11 = s1 * f0 + c1 * e11
        f0 = c23 * e02 + s23 * e22
        R22 = c23 * e22 - s23 * e02
        R02 = c1 * f0 - s1 * e12
        R12 = s1 * f0 + c1 * e12
        cx1 = a1 + c2_len * s2 + c3_len * s23 + a2 * c23
        cz1 = c2_len * c2 + c3_len * c23 - a2 * s23
        d = c1 * cx1 - s1 * b + c4_len * R02 - Tx
        pos_sq = d * d
        d = s1 * cx1 + c1 * b + c4_len * R12 - Ty
        pos_sq = pos_sq + d * d
        d = cz1 + (c1_len + c4_len * R22) - Tz
        pos_sq = pos_sq + d * d
        if not pos_sq <= tol_sq:
            out.append(False)
            continue
        d = R00 - T00
        rot_sq = d * d
        d = R01 - T01
        rot_sq = rot_sq + d * d
        d = R02 - T02
        rot_sq = rot_sq + d * d
        d = R10 - T10
        rot_sq = rot_sq + d * d
        d = R11 - T11
        rot_sq = rot_sq + d * d
        d = R12 - T12
        rot_sq = rot_sq + d * d
        d = R20 - T20
        rot_sq = rot_sq + d * d
        d = R21 - T21
        rot_sq = rot_sq + d * d
        d = R22 - T22
        rot_sq = rot_sq + d * d
        out.append(0.5 * rot_sq <= tol_sq)
    return out


def within_limits(
    branches: Branches, lower: Sequence[float], upper: Sequence[float], *, slack: float = 1e-12
) -> Branches:
    """``solutions_within_limits`` of one pose's branches: each joint kept, else shifted by −2π, else +2π
    into [lower − slack, upper + slack], then clipped onto [lower, upper]; a branch with a joint that fits
    neither way becomes invalid (NaN). lower, upper: (6,) checked finite limits [rad]."""
    lo = [v - slack for v in lower]
    hi = [v + slack for v in upper]
    q_in, valid_in = branches
    q: list[list[float]] = [NAN_JOINTS] * 8
    valid = [False] * 8
    for b in range(8):
        if not valid_in[b]:
            continue
        out = [0.0] * 6
        ok = True
        for j in range(6):
            v = q_in[b][j]
            if not lo[j] <= v <= hi[j]:
                for shift in (-_TWO_PI, _TWO_PI):
                    shifted = v + shift
                    if lo[j] <= shifted <= hi[j]:
                        v = shifted
                        break
                else:
                    ok = False
                    break
            out[j] = min(max(v, lower[j]), upper[j])
        if ok:
            q[b] = out
            valid[b] = True
    return q, valid


def nearest_branch(branches: Branches, q_ref: Sequence[float], weights: Sequence[float]) -> int | None:
    """Index of the valid branch nearest q_ref (6,) [rad] in ``Σ_j w_j·(q_j − q_ref,j)²``, −1 when none.

    None when two valid branches are within a relative 1e-9 of each other (or a distance is not finite):
    numpy's ``@`` may order that tie differently, so the caller lets ``nearest_solution`` decide.
    """
    q, valid = branches
    best = -1
    best_d = math.inf
    dists: list[float] = []
    for b in range(8):
        if not valid[b]:
            continue
        d = 0.0
        for j in range(6):
            dq = q[b][j] - q_ref[j]
            d += weights[j] * (dq * dq)
        if not math.isfinite(d):
            return None
        dists.append(d)
        if d < best_d:
            best, best_d = b, d
    if best < 0:
        return -1
    gap = _TIE_RELATIVE * best_d
    if sum(1 for d in dists if d - best_d <= gap) > 1:
        return None
    return best
