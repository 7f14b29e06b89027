"""Step 2 of a selection cycle: every candidate's IK, each pose on the branch the robot follows.

Per robot and candidate grasp (C per robot), two batched IK stages shared by every robot of one arm model
(robots.kinematics.arm_model.ik_arms_indexed_all, each pose in its own arm's base frame):

- stage A: the object now, the k predicted means and the pre-grasp pose (C, k+2);
- stage B: the P sample poses of Ω (robots.selection.cycle_samples) for the candidates that reach the object
  now ("live"): Eq. (5)'s targets and, when M ≠ N, Eq. (7)'s sources, their Jacobians serve §C.

Every pose of a candidate is solved on ONE branch (robots.kinematics.ik_branch): the branch of the robot's
measured joints when it is on the object (active, or holding), else the branch its approach to that grasp
ends on. A pose that branch does not reach within limits is unreachable, never solved on a twin branch the
arm could only reach by a flip.

The stage-B rows of the candidates that were live last cycle join the stage-A call (one OPW call per cycle in
the steady state, :attr:`CandidateIkSolver.live_last`); a candidate that became live gets them in a second
call, one that no longer is wastes its rows: the same numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.kinematics.arm_model import ArmModel, ik_arms_indexed_all
from robots.kinematics.cube_grasps import pregrasp_pose
from robots.kinematics.ik_branch import approach_branches, measured_branches, on_branch
from robots.kinematics.ik_solution import IkSolution, OpwSolutions
from robots.selection.cycle_samples import CycleSamples
from robots.selection.selection_result import RobotInput

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]

RobotGrasps = tuple[RobotInput, tuple[int, ...]]
"""A robot and its candidate grasps (C,) this cycle."""


@dataclass(frozen=True, slots=True)
class CandidateIk:
    """One robot's C candidates after the IK: the joints of stage A and the live candidates' stage-B joints."""

    robot: RobotInput
    """The robot's input (measured joints, grasp, holding)."""
    grasps: tuple[int, ...]
    """(C,) the candidate grasps."""
    T_tool_object: Array
    """(C, 4, 4) the object in the tool frame per candidate."""
    q: Array
    """(C, k+2, 6) [rad] the joints with the object now, at the k means, at the pre-grasp; for the active robot
    row 0 is its measured joints; undefined where not :attr:`reachable`."""
    reachable: BoolArray
    """(C, k+2) the pose is reachable on the candidate's branch (the active robot's row 0: True)."""
    q_safe: Array
    """(C, k+2, 6) [rad] :attr:`q` with 0 where unreachable (safe to put through FK)."""
    theta_means: Array
    """(C, k+1, 6) [rad] θ_t of Eq. (1) along the means (NaN where unreachable)."""
    live: IntArray
    """(L,) the candidates that reach the object now (the others have Φ = 0 and t'_imp = 0)."""
    samples: IkSolution | None
    """The IK of the P sample poses of each live candidate, live-major (L·P rows); None without any."""


class CandidateIkSolver:
    """Stages A and B of every robot's candidates (see the module docstring)."""

    def __init__(self, arms: dict[str, ArmModel], T_object_tool: Array, *, pregrasp_standoff_m: float) -> None:
        """``T_object_tool``: (n, 4, 4) the grasps (``object_grasps``); ``pregrasp_standoff_m`` [m]: the tool's
        back-off along its own −z at the pre-grasp."""
        self._arms = arms
        self._T_object_tool = T_object_tool
        self._standoff = pregrasp_standoff_m
        self.live_last: dict[str, frozenset[int]] = {}
        """Each robot's grasps that reached the object last cycle: their stage-B IK joins the stage-A call."""

    def solve(
        self,
        todo: Sequence[RobotGrasps],
        T_tool_object: Array,
        T_means: Array,
        samples: CycleSamples,
        active: RobotInput | None,
    ) -> list[CandidateIk]:
        """Stages A and B for every robot of ``todo`` (robot, its C grasps), one :class:`CandidateIk` each.
        ``T_tool_object`` (n, 4, 4): the object in the tool frame per grasp; ``T_means`` (k+1, 4, 4): the
        object's means (row 0 now); ``active``: the robot holding the object for the task, if any."""
        k = T_means.shape[0] - 1
        arms = [self._arms[r.robot_id] for r, _ in todo]
        T_to_all = [T_tool_object[list(g)] for _, g in todo]  # (C, 4, 4) each
        # stage A, every candidate: the object now, the k means and the pre-grasp; in the same IK call the
        # stage-B samples of the candidates that reached the object last cycle (they usually still do: one OPW
        # call instead of two; a guess that turns out wrong only costs its rows, a missed one gets its own call)
        T_b = samples.ik_poses()  # (P, 4, 4)
        P = T_b.shape[0]
        # row (c, j) of the stage-A block: the object at T_means[j] (j ≤ k) or at candidate c's pre-grasp pose
        # (j = k+1), held on grasp c; then the P sample rows of each guessed candidate (object at T_b[p])
        T_o_all, obj_all, grasp_all, guessed = [], [], [], []
        for (r, grasps), T_to in zip(todo, T_to_all, strict=True):
            C = len(grasps)
            T_ot = self._T_object_tool[list(grasps)]
            T_pre = pregrasp_pose(T_means[0], T_ot, self._standoff) @ T_to  # object at pre-grasp
            last = self.live_last.get(r.robot_id, frozenset())
            g = [c for c, grasp in enumerate(grasps) if grasp in last]
            guessed.append(g)
            T_o_all.append(np.concatenate([T_means, T_pre, T_b]))  # (k+1 + C + P, 4, 4)
            obj_a = np.empty((C, k + 2), dtype=np.int64)
            obj_a[:, : k + 1] = np.arange(k + 1)
            obj_a[:, k + 1] = np.arange(k + 1, k + 1 + C)
            obj_b = np.tile(np.arange(k + 1 + C, k + 1 + C + P, dtype=np.int64), len(g))
            obj_all.append(np.concatenate([obj_a.reshape(-1), obj_b]))
            grasp_all.append(np.concatenate([np.repeat(np.arange(C, dtype=np.int64), k + 2), np.repeat(g, P)]))
        sols_ab = ik_arms_indexed_all(arms, T_o_all, obj_all, T_to_all, grasp_all)  # rigid by construction
        # every pose of a candidate on the branch its robot is on (or will be after its approach), never on a
        # branch it cannot reach without a flip (robots.kinematics.ik_branch)
        branches = [
            candidate_branches(r, active, sol, len(g), k) for (r, g), sol in zip(todo, sols_ab, strict=True)
        ]
        stage_a: list[tuple[Array, BoolArray]] = []
        for (r, grasps), sol, (b, ref) in zip(todo, sols_ab, branches, strict=True):
            C = len(grasps)
            ik = _branch_rows(sol, 0, C * (k + 2), np.repeat(b, k + 2), np.repeat(ref, k + 2, axis=0))
            Q = ik.q.reshape(C, k + 2, 6)
            ok = ik.reachable.reshape(C, k + 2)
            if r is active:  # the active robot is where it is: its measured joints, not an IK branch
                Q[:, 0] = r.q
                ok[:, 0] = True
            stage_a.append((Q, ok))
        live = [np.flatnonzero(ok[:, 0]) for _, ok in stage_a]
        # stage B: the P sample poses of every live candidate (those that reach the object now), from the
        # speculative rows of the first call, the missed ones in a second call
        stage_b = self._stage_b(todo, arms, T_to_all, live, guessed, sols_ab, branches, T_b, k)
        return [
            CandidateIk(
                robot=r,
                grasps=grasps,
                T_tool_object=T_to,
                q=Q,
                reachable=ok,
                q_safe=np.where(ok[..., None], Q, 0.0),
                theta_means=np.where(ok[:, : k + 1, None], Q[:, : k + 1], np.nan),
                live=lv,
                samples=sb,
            )
            for (r, grasps), T_to, (Q, ok), lv, sb in zip(todo, T_to_all, stage_a, live, stage_b, strict=True)
        ]

    def _stage_b(
        self,
        todo: Sequence[RobotGrasps],
        arms: list[ArmModel],
        T_to_all: list[Array],
        live: list[IntArray],
        guessed: list[list[int]],
        sols_ab: list[OpwSolutions],
        branches: list[tuple[IntArray, Array]],
        T_b: Array,
        k: int,
    ) -> list[IkSolution | None]:
        """Per robot, the IK of the P sample poses ``T_b`` (P, 4, 4) of each of its ``live`` candidates,
        live-major (None without live candidates), each candidate on its branch (``branches[i]``: (C,) and the
        configurations (C, 6) its poses are reached from, see :func:`candidate_branches`): the rows the first
        call solved for the ``guessed`` candidates (after their (C, k+2) stage-A rows), the others solved now
        in one call. Remembers who is live for the next cycle's guess. The same numbers as one call per robot
        (IK is per pose)."""
        P = T_b.shape[0]
        missing = [[c for c in lv.tolist() if c not in g] for lv, g in zip(live, guessed, strict=True)]
        todo_m = [i for i, mi in enumerate(missing) if mi]
        extra_iks = (
            ik_arms_indexed_all(
                [arms[i] for i in todo_m],
                [T_b] * len(todo_m),
                [np.tile(np.arange(P, dtype=np.int64), len(missing[i])) for i in todo_m],
                [T_to_all[i] for i in todo_m],
                [np.repeat(np.asarray(missing[i], dtype=np.int64), P) for i in todo_m],
            )
            if todo_m
            else []
        )
        out: list[IkSolution | None] = []
        for i, ((r, grasps), lv, g) in enumerate(zip(todo, live, guessed, strict=True)):
            self.live_last[r.robot_id] = frozenset(grasps[c] for c in lv.tolist())
            if not lv.size:
                out.append(None)
                continue
            base = len(grasps) * (k + 2)
            b, ref = branches[i]
            if lv.tolist() == g:  # the guess was right (the steady state): the first call's rows as they are
                rows_b, rows_ref = np.repeat(b[lv], P), np.repeat(ref[lv], P, axis=0)
                out.append(_branch_rows(sols_ab[i], base, base + len(g) * P, rows_b, rows_ref))
                continue
            parts = []
            for c in lv.tolist():
                if c in g:
                    start = base + g.index(c) * P
                    parts.append(_branch_rows(sols_ab[i], start, start + P, np.full(P, b[c]), ref[c]))
                else:
                    start = missing[i].index(c) * P
                    sol_m = extra_iks[todo_m.index(i)]
                    parts.append(_branch_rows(sol_m, start, start + P, np.full(P, b[c]), ref[c]))
            out.append(
                IkSolution(
                    q=np.concatenate([s.q for s in parts]),
                    reachable=np.concatenate([s.reachable for s in parts]),
                    branch=np.concatenate([s.branch for s in parts]),
                )
            )
        return out


def candidate_branches(
    r: RobotInput, active: RobotInput | None, sol: OpwSolutions, C: int, k: int
) -> tuple[IntArray, Array]:
    """The IK branch (C,) of each of robot ``r``'s C candidates (robots.kinematics.ik_branch) and the
    configuration (C, 6) [rad] its poses are reached from continuously (NaN: none), from its stage-A rows
    ``sol`` ((C, k+2) rows first: the object now, the k means, the pre-grasp): on the object (active, or
    holding), the branch of its measured joints and those joints; else the branch its approach to each
    grasp ends on and its grasp configuration there."""
    q = sol.q[: C * (k + 2)].reshape(C, k + 2, 8, 6)
    valid = sol.valid[: C * (k + 2)].reshape(C, k + 2, 8)
    now = OpwSolutions(q=q[:, 0], valid=valid[:, 0])
    if r is active or r.holding:
        return measured_branches(now, r.q), np.broadcast_to(r.q, (C, 6))
    b = approach_branches(OpwSolutions(q=q[:, k + 1], valid=valid[:, k + 1]), now, r.q)
    return b, on_branch(now, b).q


def _branch_rows(sol: OpwSolutions, start: int, stop: int, branch: IntArray, q_ref: Array) -> IkSolution:
    """Rows ``start:stop`` of the branches ``sol``, each on its ``branch`` (stop − start,) (−1: none) and
    reached continuously from ``q_ref`` (stop − start, 6) or (6,) [rad] (:func:`on_branch`)."""
    return on_branch(OpwSolutions(q=sol.q[start:stop], valid=sol.valid[start:stop]), branch, q_ref)
