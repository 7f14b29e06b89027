"""Closed-form inverse kinematics of an ortho-parallel arm with a spherical wrist (OPW), batched with numpy.

Brandstötter, Angerer, Hofbaur (2014), the method of ROS-Industrial's ``opw_kinematics``; the chain and the
parameters are in :mod:`robots.kinematics.opw_parameters`. Every pose yields up to 8 branches:
2 shoulder (wrist centre in front of / behind axis 1) × 2 elbow × 2 wrist (flip). The IK gives the joints
the selection needs at every predicted point (§III-B, "θ_t = IK(p_t)") and for every free grasp of a
candidate arm.

Derivation (internal angles θ, see :mod:`~robots.kinematics.opw_parameters` for the chain):

- Wrist centre ``C = p − c4 · R·ẑ``. In the frame turned by θ1 it is ``(cx1, b, cz1 + c1)``, so with
  ``s = √(Cx² + Cy² − b²)``: ``θ1 = atan2(Cy, Cx) − atan2(b, s)`` (front, cx1 = s) or
  ``atan2(Cy, Cx) + atan2(b, s) − π`` (behind, cx1 = −s). ``Cx² + Cy² < b²`` has no solution.
- Planar arm in the (x, z) plane of joint 2, ``X = cx1 − a1``, ``Z = Cz − c1``, forearm ``k = √(a2² + c3²)``
  at ``ψ3 = atan2(a2, c3)``, ``φ = θ3 + ψ3``: law of cosines ``cos φ = (X² + Z² − c2² − k²) / (2·c2·k)``,
  ``φ = ±acos(·)`` (no solution when |cos φ| > 1), ``θ2 = atan2(X, Z) − atan2(k·sin φ, c2 + k·cos φ)``.
- Wrist: ``M = (Rz(θ1)·Ry(θ2 + θ3))ᵀ · R = Rz(θ4)·Ry(θ5)·Rz(θ6)``, so ``θ5 = atan2(√(M02² + M12²), M22)``,
  ``θ4 = atan2(M12, M02)``, and θ6 from ``Rz(θ6) = Ry(θ5)ᵀ·Rz(θ4)ᵀ·M`` (consistent with the θ4 used, so the
  wrist is exact even close to the singularity). The flipped wrist is ``(θ4 + π, −θ5, θ6 + π)``.
- **Wrist singularity** (``sin θ5 < 1e-12``, axes 4 and 6 aligned): only θ4 + θ6 is defined; we set **θ4 = 0**
  and put the whole rotation in θ6, on both wrist branches (which then coincide). A caller that wants to keep
  q4 still can rotate q4 and q6 against each other there.

Each returned branch is checked by its own forward kinematics: a branch whose FK misses the pose by more than
1e-9 m in position or 1e-9 rad in rotation is marked invalid (its q is NaN), so an unreachable pose yields no
branch, never a wrong one.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import numpy.typing as npt

from robots.kinematics.ik_solution import IkSolution, OpwSolutions
from robots.kinematics.kinematics_errors import InvalidJointInputError, InvalidPoseError
from robots.kinematics.opw_parameters import RX60_OPW, OpwParameters

__all__ = [
    "RESIDUAL_TOLERANCE",
    "IkSolution",
    "OpwSolutions",
    "forward_kinematics_opw",
    "nearest_solution",
    "nearest_solution_unchecked",
    "opw_inverse_kinematics",
    "opw_inverse_kinematics_within_limits",
    "solutions_within_limits",
]

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

RESIDUAL_TOLERANCE = 1e-9
"""A branch is valid when its FK is within this of the pose: [m] in position, [rad] in rotation."""
ROTATION_TOLERANCE = 1e-6
"""Input rotations farther than this from orthonormal (max |RᵀR − I|) are refused, not solved."""
WRIST_SINGULAR_SIN = 1e-12
"""|sin θ5| below this is the wrist singularity: θ4 := 0 (see the module docstring)."""
_CLIP_SLACK = 1e-12
"""Arguments of √ and acos this far out of range (rounding at the workspace border) are clipped; the FK check
decides whether the clipped branch is a solution."""
_TWO_PI = 2.0 * math.pi
_BLOCK = 2048
"""Poses solved per block (measured best of 512..16384 on the 2-core dev machine, benchmarks/)."""


def _wrap_pi(angle: Array) -> Array:
    """Angles [rad] wrapped into [−π, π] in place (same array returned)."""
    angle -= _TWO_PI * np.round(angle / _TWO_PI)
    return angle


def _as_pose_batch(T_base_flange: npt.ArrayLike) -> Array:
    """(n, 4, 4) float64 poses (a (4, 4) pose gives n = 1); refuses non-finite or non-rigid input."""
    T = np.asarray(T_base_flange, dtype=np.float64)
    if T.shape == (4, 4):
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise InvalidPoseError(f"expected shape (4, 4) or (n, 4, 4), got {T.shape}")
    bad = ~np.isfinite(T).all(axis=(1, 2))
    if bad.any():
        raise InvalidPoseError("non-finite entries", tuple(np.flatnonzero(bad).tolist()))
    bottom = np.abs(T[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
    bad = bottom > 1e-12
    if bad.any():
        raise InvalidPoseError("bottom row is not [0, 0, 0, 1]", tuple(np.flatnonzero(bad).tolist()))
    # RᵀR = I within the tolerance and det R > 0 (a rotation, not a reflection)
    R = T[:, :3, :3]
    gram = np.matmul(R.transpose(0, 2, 1), R)
    gram[:, [0, 1, 2], [0, 1, 2]] -= 1.0
    gram_err = np.abs(gram).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = (gram_err > ROTATION_TOLERANCE) | (det <= 0.0)
    if bad.any():
        raise InvalidPoseError(
            f"rotation is not orthonormal with det +1 (tolerance {ROTATION_TOLERANCE})",
            tuple(np.flatnonzero(bad).tolist()),
        )
    return T


def _as_joint_batch(q: npt.ArrayLike, name: str) -> Array:
    Q = np.asarray(q, dtype=np.float64)
    if Q.ndim == 1:
        Q = Q[None]
    if Q.ndim != 2 or Q.shape[1] != 6:
        raise InvalidJointInputError(f"{name} must have shape (6,) or (n, 6), got {np.shape(q)}")
    return Q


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


def forward_kinematics_opw(q: npt.ArrayLike, params: OpwParameters = RX60_OPW) -> Array:
    """T_base_flange (n, 4, 4) of joints q (n, 6) or (6,) [rad]: the OPW chain in plain numpy.

    For tests and as a cross-check of pinocchio (which is the reference for the URDF); a (6,) input still
    gives (1, 4, 4).
    """
    Q = _as_joint_batch(q, "q")
    if not np.isfinite(Q).all():
        raise InvalidJointInputError("q has non-finite entries")
    entries = _flange_pose_entries(_internal_angles([Q[:, j].copy() for j in range(6)], params), params)
    T = np.zeros((Q.shape[0], 4, 4))
    for i in range(3):
        for j in range(3):
            T[:, i, j] = entries[3 * i + j]
        T[:, i, 3] = entries[9 + i]
    T[:, 3, 3] = 1.0
    return T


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


def opw_inverse_kinematics(
    T_base_flange: npt.ArrayLike, params: OpwParameters = RX60_OPW, *, validate: bool = True
) -> OpwSolutions:
    """All 8 IK branches of flange poses in the arm's base frame.

    T_base_flange: (n, 4, 4) or (4, 4) rigid transforms [m]. Returns :class:`OpwSolutions` with
    q (n, 8, 6) [rad] wrapped into [−π, π] (NaN where a branch has no real solution) and valid (n, 8);
    a (4, 4) input gives n = 1. Branch order and the wrist singularity are in the module docstring.
    Raises InvalidPoseError (nothing computed) for a non-finite or non-rigid pose.

    Vectorised over the poses; large batches are solved in blocks of ``_BLOCK`` poses so that the
    temporaries stay in the CPU cache (about 2.5x faster at n = 100,000 than one block).
    ``validate=False`` skips the input checks, for a caller that built (n, 4, 4) rigid poses itself (the
    per-cycle evaluator); every branch is still checked by its own FK.
    """
    few = _solve_few(T_base_flange, params, validate)
    if few is not None:
        return few
    T = (
        _as_pose_batch(T_base_flange)
        if validate
        else np.asarray(T_base_flange, dtype=np.float64).reshape(-1, 4, 4)
    )
    n = T.shape[0]
    q = np.empty((n, 8, 6))
    valid = np.empty((n, 8), dtype=bool)
    for start in range(0, n, _BLOCK):
        stop = min(start + _BLOCK, n)
        q[start:stop], valid[start:stop] = _solve_block(T[start:stop], params)
    return OpwSolutions(q=q, valid=valid)


def _solve_few(T_base_flange: npt.ArrayLike, params: OpwParameters, validate: bool) -> OpwSolutions | None:
    """:func:`opw_inverse_kinematics` of at most ``FEW_POSES_MAX`` finite, clearly valid poses by the scalar
    path (:mod:`robots.kinematics.opw_few_poses`, the same numbers); None: the batched path decides."""
    from robots.kinematics import opw_few_poses as few  # imports this module's constants

    T = np.asarray(T_base_flange, dtype=np.float64)
    if validate:
        if T.shape == (4, 4):
            T = T[None]
        elif T.ndim != 3 or T.shape[1:] != (4, 4):
            return None
    elif T.size % 16:
        return None
    else:
        T = T.reshape(-1, 4, 4)
    if not 1 <= T.shape[0] <= few.FEW_POSES_MAX:
        return None
    poses = T.tolist()
    check = few.clearly_flange_pose if validate else few.is_finite
    if not all(check(P) for P in poses):
        return None
    branches = [few.solve_pose(P, params) for P in poses]
    return OpwSolutions(q=np.array([b[0] for b in branches]), valid=np.array([b[1] for b in branches]))


def opw_inverse_kinematics_within_limits(
    T_base_flange: Array,
    params: OpwParameters,
    q_lower: Array,
    q_upper: Array,
    *,
    slack: float = 1e-12,
) -> OpwSolutions:
    """``solutions_within_limits(opw_inverse_kinematics(T_base_flange, params, validate=False), q_lower,
    q_upper, slack=slack)``, the same numbers, with each branch's FK check done only where the branch is
    real and within the limits (the others are invalid either way; in the selection cycle most are).

    For a caller that built (n, 4, 4) rigid poses itself (nothing is validated: the per-cycle evaluator's
    batched IK); q_lower, q_upper (6,) [rad] finite, lower ≤ upper.
    """
    T = np.asarray(T_base_flange, dtype=np.float64).reshape(-1, 4, 4)
    n = T.shape[0]
    q = np.empty((n, 8, 6))
    real = np.empty((n, 8), dtype=bool)
    for start in range(0, n, _BLOCK):
        stop = min(start + _BLOCK, n)
        q[start:stop], real[start:stop] = _solve_block(T[start:stop], params, check_residual=False)
    # q is NaN where a branch is not real; the limits as in solutions_within_limits, on the same values
    lim = _within_limits(
        OpwSolutions(q=q, valid=real),
        np.asarray(q_lower, dtype=np.float64),
        np.asarray(q_upper, dtype=np.float64),
        slack,
    )
    rows, branches = np.nonzero(lim.valid)
    if rows.size:  # the FK check of the branches left, on their joints before the limits' ±2π shifts
        q_chk = q[rows, branches]  # (m, 6)
        ok = _residual_ok([q_chk[:, j].copy()[:, None] for j in range(6)], T[rows], params)[:, 0]
        bad = np.zeros_like(lim.valid)
        bad[rows[~ok], branches[~ok]] = True
        lim.valid[bad] = False
        lim.q[bad] = np.nan
    return lim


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


def solutions_within_limits(
    sol: OpwSolutions, q_lower: npt.ArrayLike, q_upper: npt.ArrayLike, *, slack: float = 1e-12
) -> OpwSolutions:
    """The branches of ``sol`` that respect the joint limits, each joint wrapped into them by ±2π.

    q_lower, q_upper: (6,) [rad]. Per joint the value itself is kept when inside, else q − 2π or q + 2π when
    that lands inside (for a range wider than 2π only one of the equivalent angles is listed: the value itself
    first, then q − 2π, then q + 2π). A value within ``slack`` [rad] outside a limit (rounding of a pose taken
    at the limit) is set onto the limit. Branches with any joint out of limits become invalid (NaN).
    """
    lower = np.asarray(q_lower, dtype=np.float64)
    upper = np.asarray(q_upper, dtype=np.float64)
    if lower.shape != (6,) or upper.shape != (6,):
        raise InvalidJointInputError(f"limits must have shape (6,), got {lower.shape} and {upper.shape}")
    if not (np.isfinite(lower).all() and np.isfinite(upper).all()) or (lower > upper).any():
        raise InvalidJointInputError(f"limits must be finite with lower ≤ upper, got {lower} and {upper}")
    return _within_limits(sol, lower, upper, slack)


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


def nearest_solution(
    sol: OpwSolutions, q_ref: npt.ArrayLike, *, weights: npt.ArrayLike | None = None
) -> IkSolution:
    """Per pose, the valid branch nearest ``q_ref`` in weighted joint distance ``Σ_j w_j·(q_j − q_ref,j)²``.

    q_ref: (6,) or (n, 6) [rad]; weights: (6,) ≥ 0 (None: all 1). Unreachable rows (no valid branch) are NaN
    with branch −1. Ties go to the lowest branch index.
    """
    n = sol.q.shape[0]
    ref = _as_joint_batch(q_ref, "q_ref")
    if ref.shape[0] not in (1, n):
        raise InvalidJointInputError(f"q_ref must have shape (6,) or ({n}, 6), got {np.shape(q_ref)}")
    if not np.isfinite(ref).all():
        raise InvalidJointInputError("q_ref has non-finite entries")
    w = _UNIT_WEIGHTS if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (6,) or not np.isfinite(w).all() or (w < 0.0).any():
        raise InvalidJointInputError(f"weights must be 6 finite values ≥ 0, got {weights!r}")
    return nearest_solution_unchecked(sol, ref, w)


_UNIT_WEIGHTS = np.ones(6)
_UNIT_WEIGHTS.flags.writeable = False


def nearest_solution_unchecked(sol: OpwSolutions, ref: Array, w: Array = _UNIT_WEIGHTS) -> IkSolution:
    """:func:`nearest_solution` of checked inputs: ``ref`` (1, 6) or (n, 6) finite [rad], ``w`` (6,) ≥ 0.

    The batched IK's internal path (:func:`robots.kinematics.arm_model.ik_arms`), the same numbers.
    """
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
