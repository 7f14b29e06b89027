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
Eq. (1), ψ = 0 in Eq. (5)), never solved on another branch the arm cannot get to without a flip. Before this,
the nearest branch within limits was taken for every pose: a wrist running into J6's limit was scored on its
flipped twin (J6 mid-range), so RJ *rose* as the arm neared the limit (issue 11).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robots.kinematics.ik_solution import IkSolution, OpwSolutions
from robots.kinematics.opw_inverse_kinematics import nearest_solution_unchecked

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

__all__ = ["approach_branches", "measured_branches", "on_branch"]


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


def on_branch(sol: OpwSolutions, branch: npt.ArrayLike) -> IkSolution:
    """Each pose's configuration on a given branch: IkSolution(q (n, 6) [rad], reachable (n,), branch (n,)).

    Args:
        sol: (n, 8, 6) the branches within limits of n poses.
        branch: (n,) the branch of each row (−1: none; the row is unreachable).

    A row whose branch is not valid (out of the limits, or no solution there) is unreachable: NaN, branch −1,
    even when another branch would reach the pose.
    """
    b = np.asarray(branch, dtype=np.int64)
    n = sol.q.shape[0]
    rows = np.arange(n)
    pick = np.maximum(b, 0)
    ok = sol.valid[rows, pick] & (b >= 0)
    q = np.where(ok[:, None], sol.q[rows, pick], np.nan)
    return IkSolution(q=q, reachable=ok, branch=np.where(ok, b, -1))
