"""The OPW IK as it was in batched numpy before the numba kernels (robots/kinematics/opw_kernels.py).

Kept ONLY as the independent reference that tests/robots/kinematics/test_opw_kernels.py compares the kernels
against (random poses, singular and border cases): the same formulas, vectorised over poses and branches,
with numpy's own transcendental functions. Not used by any production code.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from robots.kinematics.ik_solution import IkSolution, OpwSolutions
from robots.kinematics.opw_parameters import OpwParameters

Array = npt.NDArray[np.float64]

RESIDUAL_TOLERANCE = 1e-9
WRIST_SINGULAR_SIN = 1e-12
_CLIP_SLACK = 1e-12
_TWO_PI = 2.0 * math.pi


def _wrap_pi(angle: Array) -> Array:
    """Angles [rad] wrapped into [−π, π] in place (same array returned)."""
    angle -= _TWO_PI * np.round(angle / _TWO_PI)
    return angle


def _flange_pose_entries(theta: list[Array], params: OpwParameters) -> list[Array]:
    """The 12 entries [R00, R01, R02, R10, …, R22, px, py, pz] of T_base_flange for internal angles θ.

    theta: six arrays of one shape [rad]; the chain of :mod:`~robots.kinematics.opw_parameters`. Works on
    contiguous per-joint arrays (a strided (m, 6) layout costs several times more in numpy).
    """
    t1, t2, t3, t4, t5, t6 = theta
    c1, s1 = np.cos(t1), np.sin(t1)
    c2, s2 = np.cos(t2), np.sin(t2)
    t23 = t2 + t3
    c23, s23 = np.cos(t23), np.sin(t23)
    c4, s4 = np.cos(t4), np.sin(t4)
    c5, s5 = np.cos(t5), np.sin(t5)
    c6, s6 = np.cos(t6), np.sin(t6)
    # R_ce = Rz(θ4)·Ry(θ5)·Rz(θ6)
    c4c5 = c4 * c5
    s4c5 = s4 * c5
    e = (
        (c4c5 * c6 - s4 * s6, -c4c5 * s6 - s4 * c6, c4 * s5),
        (s4c5 * c6 + c4 * s6, -s4c5 * s6 + c4 * c6, s4 * s5),
        (-s5 * c6, s5 * s6, c5),
    )
    R: list[Array] = [np.empty(0)] * 9
    for j in range(3):
        # R = Rz(θ1)·Ry(θ23)·R_ce: Ry mixes rows 0 and 2, then Rz mixes rows 0 and 1
        f0 = c23 * e[0][j] + s23 * e[2][j]
        R[6 + j] = c23 * e[2][j] - s23 * e[0][j]
        R[j] = c1 * f0 - s1 * e[1][j]
        R[3 + j] = s1 * f0 + c1 * e[1][j]
    # wrist centre Rz(θ1)·(cx1, b, cz1) + (0, 0, c1); k·sin(θ23 + ψ3) = c3·s23 + a2·c23, ψ3 = atan2(a2, c3)
    p = params
    cx1 = p.a1 + p.c2 * s2 + p.c3 * s23 + p.a2 * c23
    cz1 = p.c2 * c2 + p.c3 * c23 - p.a2 * s23
    px = c1 * cx1 - s1 * p.b + p.c4 * R[2]
    py = s1 * cx1 + c1 * p.b + p.c4 * R[5]
    pz = cz1 + (p.c1 + p.c4 * R[8])
    return [*R, px, py, pz]


def _internal_angles(q: list[Array], params: OpwParameters) -> list[Array]:
    """Robot joints (six arrays) → internal angles θ = q·sign − offset."""
    return [q[j] * params.sign_corrections[j] - params.offsets[j] for j in range(6)]


_ENTRY_ROWS = np.array([0, 0, 0, 1, 1, 1, 2, 2, 2, 0, 1, 2], dtype=np.intp)
_ENTRY_COLS = np.array([0, 1, 2, 0, 1, 2, 0, 1, 2, 3, 3, 3], dtype=np.intp)
"""Row and column in T (4, 4) of each of :func:`_flange_pose_entries`' 12 entries."""


def _residual_ok(q: list[Array], T: Array, params: OpwParameters) -> npt.NDArray[np.bool_]:
    """(n, 8) whether the FK of joints q (six (n, 8) arrays) is within RESIDUAL_TOLERANCE of T (n, 4, 4).

    Position: ‖p_fk − p‖ [m]. Rotation: ‖R_fk − R‖_F / √2, which equals 2·|sin(angle/2)| (≈ the angle [rad]
    for small errors, monotone up to π). NaN joints → False.
    """
    entries = _flange_pose_entries(_internal_angles(q, params), params)
    # the 12 squared differences at once, (12, n, B); summed along the first axis in entry order, which is
    # the sequential sum ((d0 + d1) + d2) + … of a loop over the entries
    d = np.stack(entries)
    d -= T[:, _ENTRY_ROWS, _ENTRY_COLS].T[:, :, None]
    d *= d
    rot_sq = np.sum(d[:9], axis=0)
    pos_sq = np.sum(d[9:], axis=0)
    tol_sq = RESIDUAL_TOLERANCE**2
    return (pos_sq <= tol_sq) & (0.5 * rot_sq <= tol_sq)


def solve(T: Array, params: OpwParameters, *, check_residual: bool = True) -> OpwSolutions:
    """All 8 branches of the poses T (n, 4, 4), the old ``opw_inverse_kinematics(validate=False)``."""
    q, valid = _solve_block(
        np.asarray(T, dtype=np.float64).reshape(-1, 4, 4), params, check_residual=check_residual
    )
    return OpwSolutions(q=q, valid=valid)


def _solve_block(
    T: Array, p: OpwParameters, *, check_residual: bool = True
) -> tuple[Array, npt.NDArray[np.bool_]]:
    """q (m, 8, 6) [rad] and valid (m, 8) of the validated poses T (m, 4, 4): the derivation above.

    ``check_residual=False``: valid only says the branch is real (no FK check)."""
    k = math.hypot(p.a2, p.c3)
    psi3 = math.atan2(p.a2, p.c3)

    def entry(i: int, j: int) -> Array:
        """T[:, i, j] as a contiguous (n, 1) column, to broadcast against (n, branches)."""
        return T[:, i, j].copy()[:, None]

    r02, r12, r22 = entry(0, 2), entry(1, 2), entry(2, 2)
    # wrist centre C = p − c4·R·ẑ, (n, 1) each
    cx = entry(0, 3) - p.c4 * r02
    cy = entry(1, 3) - p.c4 * r12
    cz = entry(2, 3) - p.c4 * r22

    # --- θ1, (n, 2) [front, behind]: θ1 = atan2(Cy, Cx) − atan2(b, s) or atan2(Cy, Cx) + atan2(b, s) − π
    s_sq = cx * cx + cy * cy - p.b * p.b
    shoulder_ok = s_sq >= -_CLIP_SLACK
    s = np.sqrt(np.maximum(s_sq, 0.0))
    phi_c = np.arctan2(cy, cx)
    beta = np.arctan2(p.b, s)
    theta1_2 = np.concatenate([phi_c - beta, phi_c + beta - math.pi], axis=1)

    # --- θ2, θ3 of the planar arm, (n, 4) = (front, behind) × (elbow φ ≥ 0, φ ≤ 0)
    X = np.concatenate([s - p.a1, s - p.a1, -s - p.a1, -s - p.a1], axis=1)
    Z = cz - p.c1
    cos_phi = (X * X + Z * Z - (p.c2 * p.c2 + k * k)) / (2.0 * p.c2 * k)
    elbow_ok = np.abs(cos_phi) <= 1.0 + _CLIP_SLACK
    np.clip(cos_phi, -1.0, 1.0, out=cos_phi)
    sin_phi = np.sqrt(1.0 - cos_phi * cos_phi)
    sin_phi[:, 1::2] *= -1.0
    theta2 = np.arctan2(X, Z) - np.arctan2(k * sin_phi, p.c2 + k * cos_phi)
    theta3 = np.arctan2(sin_phi, cos_phi) - psi3
    arm_ok = elbow_ok & shoulder_ok

    # --- wrist: M = (Rz(θ1)·Ry(θ23))ᵀ·R, only the entries needed, (n, 4)
    c1_2, s1_2 = np.cos(theta1_2), np.sin(theta1_2)
    c1 = np.repeat(c1_2, 2, axis=1)
    s1 = np.repeat(s1_2, 2, axis=1)
    theta1 = np.repeat(theta1_2, 2, axis=1)
    t23 = theta2 + theta3
    c23, s23 = np.cos(t23), np.sin(t23)

    def m_column(r0: Array, r1: Array, r2: Array) -> tuple[Array, Array, Array]:
        u0 = c1 * r0 + s1 * r1
        return c23 * u0 - s23 * r2, c1 * r1 - s1 * r0, s23 * u0 + c23 * r2

    m00, m10, m20 = m_column(entry(0, 0), entry(1, 0), entry(2, 0))
    m02, m12, m22 = m_column(r02, r12, r22)
    s5 = np.sqrt(m02 * m02 + m12 * m12)
    regular = s5 >= WRIST_SINGULAR_SIN
    n = T.shape[0]
    # the 9 distinct (n, 4) joint arrays: θ1, θ2, θ3, θ4, θ4 + flip, θ5, −θ5, θ6, θ6 + flip (slot order)
    theta = np.empty((9, n, 4))
    if bool(np.all(regular)):  # no pose at the wrist singularity (the common case): the where()s are no-ops
        c4, s4 = m02 / s5, m12 / s5
        np.arctan2(m12, m02, out=theta[3])
        flip: Array | float = math.pi
    else:
        safe_s5 = np.where(regular, s5, 1.0)
        c4 = np.where(regular, m02 / safe_s5, 1.0)
        s4 = np.where(regular, m12 / safe_s5, 0.0)
        theta[3] = np.where(regular, np.arctan2(m12, m02), 0.0)
        flip = np.where(regular, math.pi, 0.0)
    # Rz(θ6) = Ry(θ5)ᵀ·Rz(θ4)ᵀ·M: N00 = c5·(c4·M00 + s4·M10) − s5·M20, N10 = c4·M10 − s4·M00 (c5 = M22)
    np.arctan2(c4 * m10 - s4 * m00, m22 * (c4 * m00 + s4 * m10) - s5 * m20, out=theta[7])
    # flipped wrist (θ4 + π, −θ5, θ6 + π); at the singularity both wrist branches keep θ4 = 0 and θ6
    theta[0], theta[1], theta[2] = theta1, theta2, theta3
    np.add(theta[3], flip, out=theta[4])
    np.arctan2(s5, m22, out=theta[5])
    np.negative(theta[5], out=theta[6])
    np.add(theta[7], flip, out=theta[8])
    # robot joints q = (θ + offset)·sign, wrapped into [−π, π] (elementwise, so all slots in one pass), laid
    # out (n, 8, 6): branches (plain wrist, flipped wrist) × the 4 arm branches; joints 1–3 on both halves
    theta += _SLOT_OFFSETS[p.offsets]
    theta *= _SLOT_SIGNS[p.sign_corrections]
    _wrap_pi(theta)
    q_all = theta[_BRANCH_SLOTS].transpose(2, 0, 3, 1).reshape(n, 8, 6)
    ok = np.concatenate([arm_ok, arm_ok], axis=1)
    if check_residual:
        ok &= _residual_ok([q_all[:, :, j].copy() for j in range(6)], T, p)
    q_all[~ok] = np.nan
    return q_all, ok


_SLOT_JOINT = (0, 1, 2, 3, 3, 4, 4, 5, 5)
"""The joint of each of _solve_block's 9 joint arrays."""
_BRANCH_SLOTS = np.array([[0, 1, 2, 3, 5, 7], [0, 1, 2, 4, 6, 8]], dtype=np.intp)
"""(wrist half, joint) → slot: plain wrist (θ4, θ5, θ6), flipped wrist (θ4 + flip, −θ5, θ6 + flip)."""


class _PerSlot(dict[tuple[float, ...], Array]):
    """(9, 1, 1) per-slot values of a per-joint 6-tuple (offsets or signs), built once per tuple."""

    def __missing__(self, per_joint: tuple[float, ...]) -> Array:
        value = np.array([float(per_joint[j]) for j in _SLOT_JOINT])[:, None, None]
        value.flags.writeable = False
        self[per_joint] = value
        return value


_SLOT_OFFSETS = _PerSlot()
_SLOT_SIGNS = _PerSlot()


def _within_limits(sol: OpwSolutions, lower: Array, upper: Array, slack: float) -> OpwSolutions:
    """:func:`solutions_within_limits` of checked limits (6,) [rad] (the batched IK's internal path)."""
    lo = lower - slack
    hi = upper + slack
    q = sol.q.copy()
    inside = (q >= lo) & (q <= hi)
    for shift in (-_TWO_PI, _TWO_PI):
        shifted = q + shift
        use = ~inside & (shifted >= lo) & (shifted <= hi)
        np.copyto(q, shifted, where=use)
        inside |= use
    # = np.clip(q, lower, upper) (NaN stays NaN), without clip's slow path for (6,) bounds
    np.minimum(np.maximum(q, lower, out=q), upper, out=q)
    valid = sol.valid & inside.all(axis=2)
    np.copyto(q, np.nan, where=~valid[:, :, None])
    return OpwSolutions(q=q, valid=valid)


def within_limits(sol: OpwSolutions, lower: Array, upper: Array, slack: float = 1e-12) -> OpwSolutions:
    """The old ``solutions_within_limits`` of checked limits."""
    return _within_limits(sol, lower, upper, slack)


def nearest(sol: OpwSolutions, ref: Array, w: Array) -> IkSolution:
    """The old ``nearest_solution_unchecked``: ref (1, 6) or (n, 6), w (6,)."""
    n = sol.q.shape[0]
    delta = sol.q - ref[:, None, :]
    np.square(delta, out=delta)
    distance = delta @ w  # (n, 8), NaN on invalid branches
    distance[~sol.valid] = np.inf
    branch = np.argmin(distance, axis=1)
    reachable: npt.NDArray[np.bool_] = np.asarray(sol.valid.any(axis=1))
    q = sol.q[np.arange(n), branch].copy()
    q[~reachable] = np.nan
    return IkSolution(q=q, reachable=reachable, branch=np.where(reachable, branch, -1).astype(np.int64))
