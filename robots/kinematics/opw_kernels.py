"""The OPW closed-form IK as numba kernels: the 8 branches of n poses, the joint limits, the nearest branch.

The formulas, the branch order and every decision (reachability clip slack, wrist singularity, FK residual)
are those of :mod:`robots.kinematics.opw_inverse_kinematics` (its module docstring has the derivation); this
module is the one implementation of them, called by the batched path and the one-pose path alike. Every
kernel takes inputs its Python wrapper already checked (shapes, dtypes, finite limits) and writes into
output arrays the wrapper allocated.

Arrays: T (n, 4, 4) ``T_base_flange`` [m]; ``geom`` (7,) the OPW lengths (a1, a2, b, c1, c2, c3, c4) [m];
``offsets`` (6,) [rad] and ``signs`` (6,) ±1.0 (:class:`~robots.kinematics.opw_parameters.OpwParameters`);
q (n, 8, 6) [rad], NaN where a branch is invalid; valid (n, 8).

The transcendental functions are libm's (numba), the old numpy solver's were numpy's SIMD loops: they differ
in the last bit on some arguments, so the results equal the numpy rendering to ~1e-15, not bit for bit
(tests/robots/kinematics/test_opw_kernels.py compares them).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up
from robots.kinematics.opw_parameters import OpwParameters

Array = npt.NDArray[np.float64]

CLIP_SLACK = 1e-12
"""Arguments of √ and acos this far out of range (rounding at the workspace border) are clipped; the FK check
decides whether the clipped branch is a solution."""
WRIST_SINGULAR_SIN = 1e-12
"""|sin θ5| below this is the wrist singularity: θ4 := 0 (see the IK module docstring)."""
TWO_PI = 2.0 * math.pi


@lru_cache(maxsize=16)
def kernel_parameters(params: OpwParameters) -> tuple[Array, Array, Array]:
    """(geom (7,) [m], offsets (6,) [rad], signs (6,) ±1.0) of ``params`` as read-only float64 arrays."""
    geom = np.array([params.a1, params.a2, params.b, params.c1, params.c2, params.c3, params.c4])
    offsets = np.array(params.offsets, dtype=np.float64)
    signs = np.array(params.sign_corrections, dtype=np.float64)
    for a in (geom, offsets, signs):
        a.flags.writeable = False
    return geom, offsets, signs


@kernel
def _wrap_pi(a: float) -> float:
    """Angle [rad] wrapped into [−π, π]: a − 2π·round(a / 2π), round half to even (numpy's ``np.round``)."""
    return a - TWO_PI * np.rint(a / TWO_PI)


@kernel
def _flange_entries(q: Array, geom: Array, offsets: Array, signs: Array, out: Array) -> None:
    """The 12 entries [R00, R01, R02, R10, …, R22, px, py, pz] of T_base_flange of robot joints q (6,) [rad].

    The chain of :mod:`~robots.kinematics.opw_parameters` with internal angles θ = q·sign − offset:
    R = Rz(θ1)·Ry(θ2 + θ3)·R_ce, R_ce = Rz(θ4)·Ry(θ5)·Rz(θ6); p = wrist centre + c4·R·ẑ.
    """
    a1, a2, b, c1l, c2l, c3l, c4l = geom[0], geom[1], geom[2], geom[3], geom[4], geom[5], geom[6]
    t1 = q[0] * signs[0] - offsets[0]
    t2 = q[1] * signs[1] - offsets[1]
    t3 = q[2] * signs[2] - offsets[2]
    t4 = q[3] * signs[3] - offsets[3]
    t5 = q[4] * signs[4] - offsets[4]
    t6 = q[5] * signs[5] - offsets[5]
    c1, s1 = math.cos(t1), math.sin(t1)
    c2, s2 = math.cos(t2), math.sin(t2)
    t23 = t2 + t3
    c23, s23 = math.cos(t23), math.sin(t23)
    c4, s4 = math.cos(t4), math.sin(t4)
    c5, s5 = math.cos(t5), math.sin(t5)
    c6, s6 = math.cos(t6), math.sin(t6)
    c4c5 = c4 * c5
    s4c5 = s4 * c5
    # R_ce = Rz(θ4)·Ry(θ5)·Rz(θ6), row by row
    e00, e01, e02 = c4c5 * c6 - s4 * s6, -c4c5 * s6 - s4 * c6, c4 * s5
    e10, e11, e12 = s4c5 * c6 + c4 * s6, -s4c5 * s6 + c4 * c6, s4 * s5
    e20, e21, e22 = -s5 * c6, s5 * s6, c5
    # R = Rz(θ1)·Ry(θ23)·R_ce: Ry mixes rows 0 and 2, then Rz mixes rows 0 and 1 (column j = 0, 1, 2)
    for j in range(3):
        ej0 = e00 if j == 0 else (e01 if j == 1 else e02)
        ej1 = e10 if j == 0 else (e11 if j == 1 else e12)
        ej2 = e20 if j == 0 else (e21 if j == 1 else e22)
        f0 = c23 * ej0 + s23 * ej2
        out[6 + j] = c23 * ej2 - s23 * ej0
        out[j] = c1 * f0 - s1 * ej1
        out[3 + j] = s1 * f0 + c1 * ej1
    # wrist centre Rz(θ1)·(cx1, b, cz1) + (0, 0, c1); k·sin(θ23 + ψ3) = c3·s23 + a2·c23
    cx1 = a1 + c2l * s2 + c3l * s23 + a2 * c23
    cz1 = c2l * c2 + c3l * c23 - a2 * s23
    out[9] = c1 * cx1 - s1 * b + c4l * out[2]
    out[10] = s1 * cx1 + c1 * b + c4l * out[5]
    out[11] = cz1 + (c1l + c4l * out[8])


@kernel
def forward_kinematics_kernel(Q: Array, geom: Array, offsets: Array, signs: Array, T_out: Array) -> None:
    """T_out (n, 4, 4) = T_base_flange of the robot joints Q (n, 6) [rad]."""
    e = np.empty(12)
    for i in range(Q.shape[0]):
        _flange_entries(Q[i], geom, offsets, signs, e)
        for r in range(3):
            for c in range(3):
                T_out[i, r, c] = e[3 * r + c]
            T_out[i, r, 3] = e[9 + r]
            T_out[i, 3, r] = 0.0
        T_out[i, 3, 3] = 1.0


@kernel
def _residual_ok(q: Array, T: Array, geom: Array, offsets: Array, signs: Array, tol: float, e: Array) -> bool:
    """Whether the FK of q (6,) [rad] is within ``tol`` of T (4, 4): ‖p_fk − p‖ ≤ tol [m] and
    ‖R_fk − R‖_F / √2 = 2·|sin(angle/2)| ≤ tol [rad]. ``e`` (12,) scratch."""
    _flange_entries(q, geom, offsets, signs, e)
    rot_sq = 0.0
    for r in range(3):
        for c in range(3):
            d = e[3 * r + c] - T[r, c]
            rot_sq += d * d
    pos_sq = 0.0
    for r in range(3):
        d = e[9 + r] - T[r, 3]
        pos_sq += d * d
    tol_sq = tol * tol
    return pos_sq <= tol_sq and 0.5 * rot_sq <= tol_sq


@kernel
def _fit_limits(q: Array, lower: Array, upper: Array, slack: float, out: Array, n_joints: int = 6) -> bool:
    """``out`` (6,) = q (6,) [rad] wrapped into the limits, joint by joint: the value itself when within
    [lower − slack, upper + slack], else q − 2π, else q + 2π, then clipped onto [lower, upper]; False (out
    undefined) when a joint fits neither way. Only the first ``n_joints`` joints are looked at."""
    for j in range(n_joints):
        lo = lower[j] - slack
        hi = upper[j] + slack
        v = q[j]
        if not (v >= lo and v <= hi):
            v = q[j] + -TWO_PI
            if not (v >= lo and v <= hi):
                v = q[j] + TWO_PI
                if not (v >= lo and v <= hi):
                    return False
        out[j] = min(max(v, lower[j]), upper[j])
    return True


@kernel
def solve_opw_kernel(
    T: Array,
    geom: Array,
    offsets: Array,
    signs: Array,
    lower: Array,
    upper: Array,
    slack: float,
    use_limits: bool,
    check_residual: bool,
    tol: float,
    q_out: Array,
    valid_out: npt.NDArray[np.bool_],
) -> None:
    """The 8 OPW branches of each pose T (n, 4, 4) into q_out (n, 8, 6) [rad] and valid_out (n, 8).

    Branch k = wrist·4 + shoulder·2 + elbow (``OpwSolutions``). A branch is valid when it is real (shoulder
    and elbow within CLIP_SLACK), and, with ``use_limits``, fits [lower, upper] (``_fit_limits``: q_out then
    holds the shifted, clipped joints), and, with ``check_residual``, the FK of its joints (before the limits'
    shifts) is within ``tol`` of the pose. Invalid branches are NaN. A non-finite pose has no branch.
    """
    a1, a2, b, c1l, c2l, c3l, c4l = geom[0], geom[1], geom[2], geom[3], geom[4], geom[5], geom[6]
    k = math.hypot(a2, c3l)
    psi3 = math.atan2(a2, c3l)
    kk = c2l * c2l + k * k
    den = 2.0 * c2l * k
    theta = np.empty(6)
    qb = np.empty(6)
    q_lim = np.empty(6)
    e = np.empty(12)
    for i in range(T.shape[0]):
        for br in range(8):
            valid_out[i, br] = False
            for j in range(6):
                q_out[i, br, j] = np.nan
        Ti = T[i]
        r00, r10, r20 = Ti[0, 0], Ti[1, 0], Ti[2, 0]
        r02, r12, r22 = Ti[0, 2], Ti[1, 2], Ti[2, 2]
        # wrist centre C = p − c4·R·ẑ
        cx = Ti[0, 3] - c4l * r02
        cy = Ti[1, 3] - c4l * r12
        cz = Ti[2, 3] - c4l * r22
        # θ1 = atan2(Cy, Cx) − atan2(b, s) (front) or atan2(Cy, Cx) + atan2(b, s) − π (behind)
        s_sq = cx * cx + cy * cy - b * b
        if not s_sq >= -CLIP_SLACK:  # no shoulder solution (or a NaN pose): no branch at all
            continue
        s = math.sqrt(max(s_sq, 0.0))
        phi_c = math.atan2(cy, cx)
        beta = math.atan2(b, s)
        Z = cz - c1l
        for arm in range(4):
            shoulder = arm // 2
            theta1 = phi_c - beta if shoulder == 0 else phi_c + beta - math.pi
            X = s - a1 if shoulder == 0 else -s - a1
            # planar arm: cos φ = (X² + Z² − c2² − k²) / (2·c2·k), φ = ±acos, φ = θ3 + ψ3
            cos_phi = (X * X + Z * Z - kk) / den
            if not abs(cos_phi) <= 1.0 + CLIP_SLACK:
                continue
            cos_phi = min(max(cos_phi, -1.0), 1.0)
            sin_phi = math.sqrt(1.0 - cos_phi * cos_phi)
            if arm % 2 == 1:
                sin_phi = -sin_phi
            # θ2 = atan2(X, Z) − atan2(k·sin φ, c2 + k·cos φ), θ3 = φ − ψ3
            theta2 = math.atan2(X, Z) - math.atan2(k * sin_phi, c2l + k * cos_phi)
            theta3 = math.atan2(sin_phi, cos_phi) - psi3
            if use_limits:  # q1..q3 are shared by both wrist halves: out of limits, no need for the wrist
                qb[0] = _wrap_pi((theta1 + offsets[0]) * signs[0])
                qb[1] = _wrap_pi((theta2 + offsets[1]) * signs[1])
                qb[2] = _wrap_pi((theta3 + offsets[2]) * signs[2])
                if not _fit_limits(qb, lower, upper, slack, q_lim, 3):
                    continue
            # wrist: M = (Rz(θ1)·Ry(θ23))ᵀ·R, only the entries needed
            c1, s1 = math.cos(theta1), math.sin(theta1)
            t23 = theta2 + theta3
            c23, s23 = math.cos(t23), math.sin(t23)
            u0 = c1 * r00 + s1 * r10
            m00, m10, m20 = c23 * u0 - s23 * r20, c1 * r10 - s1 * r00, s23 * u0 + c23 * r20
            u0 = c1 * r02 + s1 * r12
            m02, m12, m22 = c23 * u0 - s23 * r22, c1 * r12 - s1 * r02, s23 * u0 + c23 * r22
            s5 = math.sqrt(m02 * m02 + m12 * m12)
            if s5 >= WRIST_SINGULAR_SIN:  # θ4 = atan2(M12, M02); flipped wrist (θ4 + π, −θ5, θ6 + π)
                c4, s4 = m02 / s5, m12 / s5
                theta4 = math.atan2(m12, m02)
                flip = math.pi
            else:  # the wrist singularity: θ4 := 0, the whole rotation in θ6, both wrist halves alike
                c4, s4 = 1.0, 0.0
                theta4 = 0.0
                flip = 0.0
            # θ6 from Rz(θ6) = Ry(θ5)ᵀ·Rz(θ4)ᵀ·M (c5 = M22); θ5 = atan2(s5, M22)
            theta6 = math.atan2(c4 * m10 - s4 * m00, m22 * (c4 * m00 + s4 * m10) - s5 * m20)
            theta5 = math.atan2(s5, m22)
            for half in range(2):
                br = 4 * half + arm
                theta[0] = theta1
                theta[1] = theta2
                theta[2] = theta3
                theta[3] = theta4 if half == 0 else theta4 + flip
                theta[4] = theta5 if half == 0 else -theta5
                theta[5] = theta6 if half == 0 else theta6 + flip
                # robot joints q = (θ + offset)·sign, wrapped into [−π, π]
                for j in range(6):
                    qb[j] = _wrap_pi((theta[j] + offsets[j]) * signs[j])
                if use_limits and not _fit_limits(qb, lower, upper, slack, q_lim):
                    continue
                if check_residual and not _residual_ok(qb, Ti, geom, offsets, signs, tol, e):
                    continue
                valid_out[i, br] = True
                for j in range(6):
                    q_out[i, br, j] = q_lim[j] if use_limits else qb[j]


@kernel
def within_limits_kernel(
    q: Array,
    valid: npt.NDArray[np.bool_],
    lower: Array,
    upper: Array,
    slack: float,
    q_out: Array,
    valid_out: npt.NDArray[np.bool_],
) -> None:
    """The branches q (n, 8, 6), valid (n, 8) wrapped into the limits (``_fit_limits``) into q_out, valid_out;
    a branch with a joint that fits neither way becomes invalid (NaN)."""
    q_lim = np.empty(6)
    for i in range(q.shape[0]):
        for br in range(8):
            ok = valid[i, br] and _fit_limits(q[i, br], lower, upper, slack, q_lim)
            valid_out[i, br] = ok
            for j in range(6):
                q_out[i, br, j] = q_lim[j] if ok else np.nan


@kernel
def nearest_kernel(
    q: Array,
    valid: npt.NDArray[np.bool_],
    ref: Array,
    w: Array,
    q_out: Array,
    reachable: npt.NDArray[np.bool_],
    branch: npt.NDArray[np.int64],
) -> None:
    """Per pose the valid branch of q (n, 8, 6) nearest ref (1, 6) or (n, 6) [rad] in Σ_j w_j·(q_j − ref_j)²
    (w (6,) ≥ 0); ties go to the lowest branch index. q_out (n, 6) NaN and branch −1 where none is valid."""
    one_ref = ref.shape[0] == 1
    for i in range(q.shape[0]):
        r = ref[0] if one_ref else ref[i]
        best = -1
        best_d = np.inf
        for br in range(8):
            if not valid[i, br]:
                continue
            d = 0.0
            for j in range(6):
                dq = q[i, br, j] - r[j]
                d += w[j] * (dq * dq)
            if best < 0 or d < best_d:
                best = br
                best_d = d
        reachable[i] = best >= 0
        branch[i] = best
        for j in range(6):
            q_out[i, j] = q[i, best, j] if best >= 0 else np.nan


@kernel
def joint_reference_status(ref: Array, w: Array) -> int:
    """0 when ref (m, 6) [rad] is finite and w (6,) finite ≥ 0; 1 when ref is not finite; 2 when w is bad."""
    for i in range(ref.shape[0]):
        for j in range(ref.shape[1]):
            if not math.isfinite(ref[i, j]):
                return 1
    for j in range(w.shape[0]):
        if not (math.isfinite(w[j]) and w[j] >= 0.0):
            return 2
    return 0


def _warm_up() -> None:
    """Every kernel once on the RX60's home pose (compiles, or loads the cache)."""
    from robots.kinematics.opw_parameters import RX60_OPW

    geom, offsets, signs = kernel_parameters(RX60_OPW)
    T = np.empty((1, 4, 4))
    forward_kinematics_kernel(np.zeros((1, 6)), geom, offsets, signs, T)
    lower, upper = np.full(6, -3.0), np.full(6, 3.0)
    q = np.empty((1, 8, 6))
    valid = np.empty((1, 8), dtype=np.bool_)
    for use_limits in (False, True):
        solve_opw_kernel(T, geom, offsets, signs, lower, upper, 1e-12, use_limits, True, 1e-9, q, valid)
    within_limits_kernel(q, valid, lower, upper, 1e-12, np.empty_like(q), np.empty_like(valid))
    reachable, branch = np.empty(1, dtype=np.bool_), np.empty(1, dtype=np.int64)
    nearest_kernel(q, valid, np.zeros((1, 6)), np.ones(6), np.empty((1, 6)), reachable, branch)
    poses_clearly_pass_kernel(T, 1e-12, 1e-6, 1e-6, 0.5)
    joint_reference_status(np.zeros((1, 6)), np.ones(6))


@kernel
def poses_clearly_pass_kernel(T: Array, row_tol: float, gram_tol: float, det_tol: float, det_min: float) -> bool:
    """True when every pose T (m, 4, 4) is finite with max|last row − [0, 0, 0, 1]| ≤ row_tol,
    max|RᵀR − I| ≤ gram_tol, |det R − 1| ≤ det_tol and det R > det_min: the IK's input checks, for its
    wrappers' fast path (they pass tolerances with a margin and let numpy decide, and raise, otherwise)."""
    for i in range(T.shape[0]):
        for r in range(4):
            for c in range(4):
                if not math.isfinite(T[i, r, c]):
                    return False
        if (
            abs(T[i, 3, 0]) > row_tol
            or abs(T[i, 3, 1]) > row_tol
            or abs(T[i, 3, 2]) > row_tol
            or abs(T[i, 3, 3] - 1.0) > row_tol
        ):
            return False
        for a in range(3):
            for b in range(a, 3):
                dot = T[i, 0, a] * T[i, 0, b] + T[i, 1, a] * T[i, 1, b] + T[i, 2, a] * T[i, 2, b]
                if abs(dot - (1.0 if a == b else 0.0)) > gram_tol:
                    return False
        R = T[i]
        det = (
            R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
            - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
            + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
        )
        if not (abs(det - 1.0) <= det_tol and det > det_min):
            return False
    return True


register_warm_up(_warm_up)
