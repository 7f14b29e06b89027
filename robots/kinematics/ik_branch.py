"""The IK branch an arm is on, and the poses it reaches on that branch without a flip.

An OPW arm has up to 8 closed-form branches per pose (:class:`~robots.kinematics.ik_solution.OpwSolutions`:
shoulder × elbow × wrist). A branch is a continuous family of configurations: while the arm follows a smooth
object motion it stays on its branch, and reaching another branch ("a flip": q4 + π, −q5, q6 + π for the
wrist; q1 + π for the shoulder; the elbow's mirror) needs a joint-space motion away from the object's path.
The branches meet only at the singularities (wrist θ5 = 0, elbow stretched, wrist centre on axis 1), where
the singularity guard of Eqs. (3)–(8) already gives Φ = 0.

So the indices of §III-B and §III-C (θ_t = IK(p_t)) solve every predicted pose of a robot on ONE branch:

- a robot on the object (the active one; an incoming one once it holds): the branch of its measured joints,
  i.e. the branch nearest its measured q at the object's pose now (the measured q itself lies on it);
- a free candidate: the branch its approach ends on. The handover plans the approach on
  :func:`robots.planning.arm_ik.approach_branch`: the branch valid along the straight leg pre-grasp → grasp
  whose pre-grasp is nearest the arm's joints. Here the same rule on the leg's two ends: among the branches
  valid at both the pre-grasp and the grasp, the one whose pre-grasp is nearest the measured q (without any,
  the branch nearest q at the grasp: its pre-grasp is then unreachable and so is the transfer, t_transf = ∞).

A predicted pose that branch does not reach within the joint limits is unreachable there (J_eval = 0 in
Eq. (1), ψ = 0 in Eq. (5)), never solved on another branch the arm cannot get to without a flip.

A branch's label alone is not continuity: a joint is wrapped into its limits by ±2π, so a wrist turning J6
past +3.18 rad shows up on its own branch at −3.1 + … (within the ±3.1 limits), a full turn away. Every
limit range of the RX60 is narrower than 2π, so the configuration an arm reaches continuously from a
reference lies within π of it, joint by joint (any other representative is outside the limits): a pose
whose branch configuration is farther than π from the reference in some joint is unreachable too
(:func:`on_branch`'s ``q_ref``: the arm's configuration now). Before this,
the nearest branch within limits was taken for every pose: a wrist running into J6's limit was scored on its
flipped twin (J6 mid-range), so RJ *rose* as the arm neared the limit (issue 11).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up
from robots.kernel_arrays import as_kernel_array, as_kernel_bools, as_kernel_indices
from robots.kinematics.ik_solution import IkSolution, OpwSolutions
from robots.kinematics.opw_inverse_kinematics import nearest_solution_unchecked

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

__all__ = ["approach_branches", "follow_branch", "measured_branches", "on_branch"]


def measured_branches(now: OpwSolutions, q_measured: npt.ArrayLike) -> IntArray:
    """(n,) the branch (0..7, −1: none valid) an arm on the object is on, for n grasps.

    Args:
        now: the branches within limits of the object's pose now, one row per grasp (n, 8, 6).
        q_measured: (6,) the arm's measured joints [rad] (finite).
    """
    ref = np.asarray(q_measured, dtype=np.float64).reshape(1, 6)
    return nearest_solution_unchecked(now, ref).branch


def approach_branches(pregrasp: OpwSolutions, grasp: OpwSolutions, q_measured: npt.ArrayLike) -> IntArray:
    """(n,) the branch a free arm will be on after approaching each of n grasps (−1: the grasp is unreachable).

    Among the branches valid at both the pre-grasp and the grasp, the one whose pre-grasp configuration is
    nearest ``q_measured`` (6,) [rad] in Σ_j (q_j − q_measured,j)² (ties: the lowest branch), as
    :func:`robots.planning.arm_ik.approach_branch` chooses the approach; where none is valid at both, the
    branch nearest ``q_measured`` at the grasp.

    Args:
        pregrasp, grasp: (n, 8, 6) the branches within limits at each grasp's pre-grasp and at the grasp.
    """
    ref = np.asarray(q_measured, dtype=np.float64).reshape(1, 6)
    both = OpwSolutions(q=pregrasp.q, valid=pregrasp.valid & grasp.valid)
    b = nearest_solution_unchecked(both, ref).branch
    none = b < 0
    if none.any():
        b[none] = nearest_solution_unchecked(grasp, ref).branch[none]
    return b


def on_branch(sol: OpwSolutions, branch: npt.ArrayLike, q_ref: npt.ArrayLike | None = None) -> IkSolution:
    """Each pose's configuration on a given branch: IkSolution(q (n, 6) [rad], reachable (n,), branch (n,)).

    Args:
        sol: (n, 8, 6) the branches within limits of n poses.
        branch: (n,) the branch of each row (−1: none; the row is unreachable).
        q_ref: (n, 6) or (6,) [rad], the configuration each row is reached from continuously (NaN: none), or
            None (no continuity check).

    A row whose branch is not valid (out of the limits, or no solution there), or (with ``q_ref``) whose
    configuration is more than π from ``q_ref`` in some joint (the branch wrapped a joint by 2π: a full turn
    away, see the module docstring), is unreachable: NaN, branch −1, even when another branch would reach
    the pose.
    """
    n = sol.q.shape[0]
    b = as_kernel_indices(np.broadcast_to(np.asarray(branch, dtype=np.int64), (n,)))
    ref = _NO_REF if q_ref is None else as_kernel_array(np.asarray(q_ref, dtype=np.float64).reshape(-1, 6))
    if ref.shape[0] not in (1, n):
        raise ValueError(f"q_ref must have shape (6,) or ({n}, 6), got {ref.shape[0]} rows")
    q = np.empty((n, 6))
    ok = np.empty(n, dtype=np.bool_)
    out_b = np.empty(n, dtype=np.int64)
    _on_branch_kernel(as_kernel_array(sol.q), as_kernel_bools(sol.valid), b, ref, q_ref is not None, q, ok, out_b)
    return IkSolution(q=q, reachable=ok, branch=out_b)


_NO_REF = np.zeros((1, 6))


@kernel
def _on_branch_kernel(
    q: Array,
    valid: npt.NDArray[np.bool_],
    branch: IntArray,
    ref: Array,
    use_ref: bool,
    q_out: Array,
    ok_out: npt.NDArray[np.bool_],
    branch_out: IntArray,
) -> None:
    """:func:`on_branch` of q (n, 8, 6), valid (n, 8), branch (n,), ref (1 or n, 6) into q_out (n, 6),
    ok_out (n,), branch_out (n,)."""
    one = ref.shape[0] == 1
    for i in range(q.shape[0]):
        b = branch[i]
        ok = b >= 0 and valid[i, b]
        if ok and use_ref:
            r = 0 if one else i
            for j in range(6):
                if not abs(q[i, b, j] - ref[r, j]) <= math.pi:  # NaN reference: not reached
                    ok = False
        ok_out[i] = ok
        branch_out[i] = b if ok else -1
        for j in range(6):
            q_out[i, j] = q[i, b, j] if ok else np.nan


def follow_branch(sol: OpwSolutions, branch: int, q_start: npt.ArrayLike) -> IkSolution:
    """The configurations along a path of n poses on one branch, each reached continuously from the
    previous one (from ``q_start`` (6,) [rad] for the first), until the branch is lost.

    Args:
        sol: (n, 8, 6) the branches within limits of the path's poses, in order.
        branch: the branch to follow (0..7).

    Returns:
        IkSolution (n rows): the path's configurations on ``branch`` (each within π of the previous one
        joint by joint, see :func:`on_branch`); from the first pose the branch does not reach on, every row
        is unreachable (the arm stops there: it cannot continue without a flip).
    """
    n = sol.q.shape[0]
    q = np.full((n, 6), np.nan)
    ok = np.zeros(n, dtype=bool)
    ref = np.asarray(q_start, dtype=np.float64)
    for i in range(n):
        step = on_branch(OpwSolutions(q=sol.q[i : i + 1], valid=sol.valid[i : i + 1]), [branch], ref)
        if not step.reachable[0]:
            break
        q[i] = ref = step.q[0]
        ok[i] = True
    return IkSolution(q=q, reachable=ok, branch=np.where(ok, branch, -1))


def _warm_up() -> None:
    sol = OpwSolutions(q=np.zeros((2, 8, 6)), valid=np.ones((2, 8), dtype=bool))
    on_branch(sol, np.array([0, -1]))
    on_branch(sol, np.array([0, 1]), np.zeros(6))
    on_branch(sol, np.array([0, 1]), np.zeros((2, 6)))


register_warm_up(_warm_up)
