"""Closed-form inverse kinematics of an ortho-parallel arm with a spherical wrist (OPW), batched.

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

The arithmetic is one set of numba kernels (:mod:`robots.kinematics.opw_kernels`), for one pose (the command
tick) as for thousands (the selection cycle); this module checks the inputs, allocates the results and keeps
the public API.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import numpy.typing as npt

from robots.kernel_arrays import as_kernel_array, as_kernel_bools
from robots.kinematics.ik_solution import IkSolution, OpwSolutions
from robots.kinematics.kinematics_errors import InvalidJointInputError, InvalidPoseError
from robots.kinematics.opw_kernels import (
    CLIP_SLACK,
    WRIST_SINGULAR_SIN,
    forward_kinematics_kernel,
    joint_reference_status,
    kernel_parameters,
    nearest_kernel,
    poses_clearly_pass_kernel,
    solve_opw_kernel,
    within_limits_kernel,
)
from robots.kinematics.opw_parameters import RX60_OPW, OpwParameters

__all__ = [
    "RESIDUAL_TOLERANCE",
    "WRIST_SINGULAR_SIN",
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
_CLIP_SLACK = CLIP_SLACK
"""Arguments of √ and acos this far out of range are clipped (the kernels' CLIP_SLACK)."""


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


def checked_flange_poses(T_base_flange: npt.ArrayLike) -> Array:
    """``_as_pose_batch(T_base_flange)``, contiguous: a kernel first passes the poses that clearly pass (half
    the rotation tolerance, det > 0.5, the same bottom-row comparison); any other input gets numpy's check,
    which accepts it or raises its InvalidPoseError."""
    T = np.asarray(T_base_flange, dtype=np.float64)
    if T.shape == (4, 4):
        T = T[None]
    if T.ndim == 3 and T.shape[1:] == (4, 4):
        T = as_kernel_array(T)
        if poses_clearly_pass_kernel(T, 1e-12, 0.5 * ROTATION_TOLERANCE, math.inf, 0.5):
            return T
    return _as_pose_batch(T)


def _as_joint_batch(q: npt.ArrayLike, name: str) -> Array:
    Q = np.asarray(q, dtype=np.float64)
    if Q.ndim == 1:
        Q = Q[None]
    if Q.ndim != 2 or Q.shape[1] != 6:
        raise InvalidJointInputError(f"{name} must have shape (6,) or (n, 6), got {np.shape(q)}")
    return Q


def forward_kinematics_opw(q: npt.ArrayLike, params: OpwParameters = RX60_OPW) -> Array:
    """T_base_flange (n, 4, 4) of joints q (n, 6) or (6,) [rad]: the OPW chain (the IK's own FK check).

    For tests and as a cross-check of pinocchio (which is the reference for the URDF); a (6,) input still
    gives (1, 4, 4).
    """
    Q = _as_joint_batch(q, "q")
    if not np.isfinite(Q).all():
        raise InvalidJointInputError("q has non-finite entries")
    T = np.empty((Q.shape[0], 4, 4))
    forward_kinematics_kernel(as_kernel_array(Q), *kernel_parameters(params), T)
    return T


def _solve(
    T: Array,
    params: OpwParameters,
    lower: Array | None,
    upper: Array | None,
    slack: float,
    *,
    check_residual: bool = True,
) -> OpwSolutions:
    """The kernel on poses T (n, 4, 4) (any float64 layout), with the limits when given (checked (6,))."""
    n = T.shape[0]
    q = np.empty((n, 8, 6))
    valid = np.empty((n, 8), dtype=np.bool_)
    use_limits = lower is not None and upper is not None
    solve_opw_kernel(
        as_kernel_array(T),
        *kernel_parameters(params),
        as_kernel_array(lower) if lower is not None else np.zeros(6),  # unused: no limits
        as_kernel_array(upper) if upper is not None else np.zeros(6),
        slack,
        use_limits,
        check_residual,
        RESIDUAL_TOLERANCE,  # read at each call (a test tightens it)
        q,
        valid,
    )
    return OpwSolutions(q=q, valid=valid)


def opw_inverse_kinematics(
    T_base_flange: npt.ArrayLike, params: OpwParameters = RX60_OPW, *, validate: bool = True
) -> OpwSolutions:
    """All 8 IK branches of flange poses in the arm's base frame.

    T_base_flange: (n, 4, 4) or (4, 4) rigid transforms [m]. Returns :class:`OpwSolutions` with
    q (n, 8, 6) [rad] wrapped into [−π, π] (NaN where a branch has no real solution) and valid (n, 8);
    a (4, 4) input gives n = 1. Branch order and the wrist singularity are in the module docstring.
    Raises InvalidPoseError (nothing computed) for a non-finite or non-rigid pose.

    ``validate=False`` skips the input checks, for a caller that built (n, 4, 4) rigid poses itself (the
    per-cycle evaluator); every branch is still checked by its own FK (a non-finite pose has no branch).
    """
    T = (
        checked_flange_poses(T_base_flange)
        if validate
        else np.asarray(T_base_flange, dtype=np.float64).reshape(-1, 4, 4)
    )
    return _solve(T, params, None, None, 0.0)


def opw_inverse_kinematics_within_limits(
    T_base_flange: Array,
    params: OpwParameters,
    q_lower: Array,
    q_upper: Array,
    *,
    slack: float = 1e-12,
) -> OpwSolutions:
    """``solutions_within_limits(opw_inverse_kinematics(T_base_flange, params, validate=False), q_lower,
    q_upper, slack=slack)``, the same numbers, in one kernel pass: each branch's FK check done only where the
    branch is real and within the limits (the others are invalid either way; in the selection cycle most are).

    For a caller that built (n, 4, 4) rigid poses itself (nothing is validated: the per-cycle evaluator's
    batched IK); q_lower, q_upper (6,) [rad] finite, lower ≤ upper.
    """
    T = np.asarray(T_base_flange, dtype=np.float64).reshape(-1, 4, 4)
    lower = as_kernel_array(q_lower)
    upper = as_kernel_array(q_upper)
    return _solve(T, params, lower, upper, slack)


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
    """:func:`solutions_within_limits` of checked limits (6,) [rad]."""
    q = np.empty(sol.q.shape)
    valid = np.empty(sol.valid.shape, dtype=np.bool_)
    within_limits_kernel(
        as_kernel_array(sol.q),
        as_kernel_bools(sol.valid),
        as_kernel_array(lower),
        as_kernel_array(upper),
        slack,
        q,
        valid,
    )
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
    try:
        w = _UNIT_WEIGHTS if weights is None else np.asarray(weights, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InvalidJointInputError(f"weights must be 6 finite values ≥ 0, got {weights!r}") from e
    status = joint_reference_status(as_kernel_array(ref), as_kernel_array(w.reshape(-1)))
    if status == 1:
        raise InvalidJointInputError("q_ref has non-finite entries")
    if w.shape != (6,) or status == 2:
        raise InvalidJointInputError(f"weights must be 6 finite values ≥ 0, got {weights!r}")
    return nearest_solution_unchecked(sol, ref, w)


_UNIT_WEIGHTS = np.ones(6)
_UNIT_WEIGHTS.flags.writeable = False


def nearest_solution_unchecked(sol: OpwSolutions, ref: Array, w: Array = _UNIT_WEIGHTS) -> IkSolution:
    """:func:`nearest_solution` of checked inputs: ``ref`` (1, 6) or (n, 6) finite [rad], ``w`` (6,) ≥ 0.

    The batched IK's internal path (:func:`robots.kinematics.arm_model.ik_arms`), the same numbers.
    """
    n = sol.q.shape[0]
    q = np.empty((n, 6))
    reachable = np.empty(n, dtype=np.bool_)
    branch = np.empty(n, dtype=np.int64)
    nearest_kernel(
        as_kernel_array(sol.q),
        as_kernel_bools(sol.valid),
        as_kernel_array(ref),
        as_kernel_array(w),
        q,
        reachable,
        branch,
    )
    return IkSolution(q=q, reachable=reachable, branch=branch)
