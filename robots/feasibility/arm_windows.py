"""Per arm and grasp, at every sample of a task: each IK branch's configuration and whether it can hold, and
whether it can grasp or release, the object there.

At sample ``i`` (object at ``T_world_object[i]``) and IK branch ``b`` (OPW branch order, ``ArmModel.ik_all``):

- **hold** (jaws closed on the cube): the branch is within the joint limits, ``σ_min`` of the scaled object
  Jacobian ``diag(I3, L·I3)·J`` (Eq. 4's scaling, L = ``dexterity.characteristic_length``) is at least
  ``dexterity.sigma_threshold`` (the singularity guard), and every link capsule but the base (it stands on what
  it is mounted on) is at least ``collision.safety_distance`` from the static obstacles and from the camera's
  line of sight (a holder's fingers excluded from the line of sight, as the guard does);
- **grasp / release**: it can hold there, and the same holds with the jaws open (the open fingers measured
  against the line of sight too, as ``CommandGuard.open_jaws_clear``), and along the straight leg to the
  pre-grasp (the tool ``pregrasp_standoff`` back along the face normal, checked at :data:`LEG_FRACTIONS` of
  it): each point reachable on the same branch (no joint moves more than :data:`BRANCH_STEP_RAD` from the
  grasp's configuration), within limits, above the singularity threshold and clear with the jaws open. The
  object is where it is at sample ``i`` for the whole leg (the leg is short next to the task's motion).

The other arms are not looked at here (the chain search checks the two arms of a handover against each other).
A task whose pose repeats (``period``) is evaluated over one period and tiled.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.collision.collision_scene import CollisionScene
from robots.geometry.se3 import pose_inverse
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import pregrasp_pose
from robots.kinematics.opw_inverse_kinematics import opw_inverse_kinematics, solutions_within_limits

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

N_BRANCHES = 8
"""OPW branches per pose."""

LEG_FRACTIONS = (1.0 / 3.0, 2.0 / 3.0, 1.0)
"""Points of the pre-grasp leg checked, as fractions of ``pregrasp_standoff``."""

BRANCH_STEP_RAD = 0.3
"""Largest joint change [rad] between two neighbouring configurations of one continuous branch (a wrist or
elbow flip moves a joint by ≳ π; a step of the task near the singularity threshold moves one by ≲ 0.15)."""


class Blocked(enum.IntEnum):
    """Why a branch cannot hold (or grasp) at a sample (0: it can)."""

    OK = 0
    UNREACHABLE = 1
    """No real IK solution on this branch (the pose is out of the arm's reach)."""
    JOINT_LIMIT = 2
    """The branch's solution has a joint outside its limits (``detail``: the joint, 1..6)."""
    SINGULAR = 3
    """σ_min below the singularity threshold."""
    COLLISION = 4
    """A link inside the safety distance of an obstacle or the line of sight (``detail``: which)."""
    OPEN_JAWS = 5
    """Grasp only: the open fingers (or a link) inside the safety distance (``detail``: of which)."""
    LEG = 6
    """Grasp only: the pre-grasp leg leaves the branch, a limit or the singularity threshold, or is blocked."""


@dataclass(frozen=True)
class GraspSamples:
    """One arm on one grasp along a task's samples."""

    robot_id: str
    grasp: int
    q: Array
    """(n, 8, 6) each branch's configuration [rad] (NaN where it has none within limits)."""
    hold: IntArray
    """(n, 8) :class:`Blocked` code of holding (0: can hold)."""
    grasp_release: IntArray
    """(n, 8) :class:`Blocked` code of grasping or releasing there (0: can; implies it can hold)."""
    detail: IntArray
    """(n, 8) the joint (1..6) of a JOINT_LIMIT, the index into ``sources`` of a COLLISION / OPEN_JAWS /
    LEG block, else −1."""
    sources: tuple[str, ...]
    """Names of what ``detail`` points to for the collision codes (obstacles, ``line_of_sight``)."""

    def describe(self, i: int, b: int, *, grasp: bool = False) -> str:
        """Why branch ``b`` cannot hold (``grasp``: grasp) at sample ``i``, in words ('' when it can)."""
        code = Blocked(int(self.grasp_release[i, b] if grasp else self.hold[i, b]))
        d = int(self.detail[i, b])
        if code == Blocked.OK:
            return ""
        if code == Blocked.JOINT_LIMIT:
            return f"J{d} limit"
        if code in (Blocked.COLLISION, Blocked.OPEN_JAWS, Blocked.LEG) and 0 <= d < len(self.sources):
            what = {Blocked.COLLISION: "near", Blocked.OPEN_JAWS: "open jaws near", Blocked.LEG: "leg near"}
            return f"{what[code]} {self.sources[d]}"
        return {
            Blocked.UNREACHABLE: "out of reach",
            Blocked.SINGULAR: "singular",
            Blocked.LEG: "pre-grasp leg",
        }.get(code, code.name.lower())


class ArmWindowSampler:
    """Evaluates :class:`GraspSamples` of one cell's arms (the cell's IK, scene and the guard's margins)."""

    def __init__(self, cell: CellConfig, arms: dict[str, ArmModel], T_object_tool: Array) -> None:
        self.cell = cell
        self.arms = arms
        self.T_object_tool = np.asarray(T_object_tool, dtype=np.float64)
        self.T_tool_object = pose_inverse(self.T_object_tool)
        self.scene = CollisionScene(cell)
        self.safety_distance = cell.method.collision.safety_distance
        self.L = cell.method.dexterity.characteristic_length
        self.sigma_threshold = cell.method.dexterity.sigma_threshold
        self.has_camera = cell.camera is not None

    # --------------------------------------------------------------------------------------------------

    def sample(self, robot_id: str, grasp: int, T_world_object: Array) -> GraspSamples:
        """Every branch of ``robot_id`` on ``grasp`` at the object poses ``T_world_object`` (n, 4, 4)."""
        return self.sample_grasps(robot_id, (grasp,), T_world_object)[0]

    def sample_grasps(self, robot_id: str, grasps: Sequence[int], T_world_object: Array) -> list[GraspSamples]:
        """:meth:`sample` of several grasps of one arm, in one pass over the (grasp, pose) rows."""
        arm = self.arms[robot_id]
        G = len(grasps)
        T_wo = np.asarray(T_world_object, dtype=np.float64)
        n = T_wo.shape[0]
        if G == 0:
            return []
        gi = np.asarray(grasps, dtype=np.int64)
        T_wo_rows = np.broadcast_to(T_wo, (G, n, 4, 4)).reshape(G * n, 4, 4)
        T_to_rows = np.repeat(self.T_tool_object[gi], n, axis=0)  # (G·n, 4, 4), grasp-major
        T_ot_rows = np.repeat(self.T_object_tool[gi], n, axis=0)
        q, hold, detail = self._branches(arm, T_wo_rows, T_to_rows)  # (G·n, 8, ...)
        ok = hold == Blocked.OK
        # σ_min of the scaled object Jacobian (the singularity guard, Eqs. 4–8)
        rows = np.flatnonzero(ok.reshape(-1))  # into (G·n·8)
        sources: tuple[str, ...] = ()
        if rows.size:
            Q = q.reshape(-1, 6)[rows]
            singular = self.sigma_min(arm, Q, T_to_rows[rows // N_BRANCHES]) < self.sigma_threshold
            flat_hold = hold.reshape(-1)
            flat_hold[rows[singular]] = Blocked.SINGULAR
            rows = rows[~singular]
        # closed jaws, fingers off the line of sight
        obj_rows = rows // N_BRANCHES  # into (G·n)
        if rows.size:
            bad, which, sources = self._blocked(
                arm, q.reshape(-1, 6)[rows], T_wo_rows[obj_rows], jaw_width=self.cell.object.size
            )
            hold.reshape(-1)[rows[bad]] = Blocked.COLLISION
            detail.reshape(-1)[rows[bad]] = which[bad]
            rows, obj_rows = rows[~bad], obj_rows[~bad]
        grasp_release = np.where(hold == Blocked.OK, Blocked.OK, hold).astype(np.int64)
        # open jaws at the grasp, line of sight on every capsule
        if rows.size:
            bad, which, sources = self._blocked(arm, q.reshape(-1, 6)[rows], T_wo_rows[obj_rows], jaw_width=None)
            grasp_release.reshape(-1)[rows[bad]] = Blocked.OPEN_JAWS
            detail.reshape(-1)[rows[bad]] = which[bad]
            rows, obj_rows = rows[~bad], obj_rows[~bad]
        # the pre-grasp leg, on the same branch
        q_ref = q.reshape(-1, 6)[rows]
        for f in LEG_FRACTIONS:
            if not rows.size:
                break
            T_w = T_wo_rows[obj_rows]
            T_to = T_to_rows[obj_rows]
            T_pre = pregrasp_pose(T_w, T_ot_rows[obj_rows], f * self.cell.object.pregrasp_standoff)
            T_virtual = T_pre @ T_to  # where the object would be if the tool at the pre-grasp held it
            q_leg, leg_ok = self._nearest_branch(arm, T_virtual, T_to, q_ref)
            idx = np.flatnonzero(leg_ok)
            if idx.size:
                singular = self.sigma_min(arm, q_leg[idx], T_to[idx]) < self.sigma_threshold
                leg_ok[idx[singular]] = False
            idx = np.flatnonzero(leg_ok)
            which = np.full(rows.size, -1, dtype=np.int64)
            if idx.size:
                bad, w, _ = self._blocked(arm, q_leg[idx], T_w[idx], jaw_width=None)
                leg_ok[idx[bad]] = False
                which[idx[bad]] = w[bad]
            fail = ~leg_ok
            grasp_release.reshape(-1)[rows[fail]] = Blocked.LEG
            detail.reshape(-1)[rows[fail]] = which[fail]
            rows, obj_rows, q_ref = rows[~fail], obj_rows[~fail], q_leg[~fail]
        shape = (G, n)
        q6, hold8, gr8, det8 = (
            q.reshape(*shape, N_BRANCHES, 6),
            hold.reshape(*shape, N_BRANCHES),
            grasp_release.reshape(*shape, N_BRANCHES),
            detail.reshape(*shape, N_BRANCHES),
        )
        return [
            GraspSamples(robot_id, int(g), q6[i], hold8[i], gr8[i], det8[i], sources) for i, g in enumerate(grasps)
        ]

    # --------------------------------------------------------------------------------------------------

    def _branches(
        self, arm: ArmModel, T_world_object: Array, T_tool_object: Array
    ) -> tuple[Array, IntArray, IntArray]:
        """(n, 8, 6) branches within limits, (n, 8) UNREACHABLE / JOINT_LIMIT / OK codes, (n, 8) the joint."""
        raw = opw_inverse_kinematics(arm.flange_targets(T_world_object, T_tool_object), arm.opw_params)
        within = solutions_within_limits(raw, arm.q_lower, arm.q_upper)
        code = np.full(raw.valid.shape, int(Blocked.OK), dtype=np.int64)
        detail = np.full(raw.valid.shape, -1, dtype=np.int64)
        code[~raw.valid] = Blocked.UNREACHABLE
        limited = raw.valid & ~within.valid
        code[limited] = Blocked.JOINT_LIMIT
        if limited.any():
            qr = raw.q[limited]  # wrapped into [−π, π]; a joint is out if neither q nor q ± 2π is inside
            lo, hi = arm.q_lower, arm.q_upper
            inside = ((qr >= lo) & (qr <= hi)) | ((qr - 2 * math.pi >= lo) & (qr - 2 * math.pi <= hi))
            inside |= (qr + 2 * math.pi >= lo) & (qr + 2 * math.pi <= hi)
            detail[limited] = np.argmin(inside, axis=1) + 1
        return within.q, code, detail

    def _nearest_branch(
        self, arm: ArmModel, T_world_object: Array, T_tool_object: Array, q_ref: Array
    ) -> tuple[Array, BoolArray]:
        """Per row, the branch within limits nearest ``q_ref`` (m, 6) and whether it is the same continuous
        branch (every joint within :data:`BRANCH_STEP_RAD`)."""
        sol = arm.ik_all(T_world_object, T_tool_object, validate=False)
        dq = np.abs(sol.q - q_ref[:, None, :]).max(axis=2)  # (m, 8), NaN where invalid
        dq = np.where(sol.valid, dq, np.inf)
        b = np.argmin(dq, axis=1)
        m = np.arange(q_ref.shape[0])
        return sol.q[m, b], dq[m, b] <= BRANCH_STEP_RAD

    def sigma_min(self, arm: ArmModel, Q: Array, T_tool_object: Array) -> Array:
        """(m,) σ_min of ``diag(I3, L·I3)·J`` [m/s per rad/s] at ``Q`` (m, 6)."""
        J = np.array(arm.object_jacobians(Q, T_tool_object), dtype=np.float64)
        J[:, 3:] *= self.L
        return np.asarray(np.linalg.svd(J, compute_uv=False)[:, -1], dtype=np.float64)

    def _blocked(
        self, arm: ArmModel, Q: Array, T_world_object: Array, *, jaw_width: float | None
    ) -> tuple[BoolArray, IntArray, tuple[str, ...]]:
        """(m,) some capsule but the base inside the safety distance, (m,) of what (index into the sources).

        ``jaw_width`` None: open jaws, every capsule against the line of sight; else closed on the cube, the
        fingers excluded from it (a holder's, as in the guard)."""
        caps = arm.capsules
        segments = arm.capsule_segments(Q) if jaw_width is None else arm.capsule_segments(Q, jaw_width=jaw_width)
        exclude = [] if jaw_width is None else [i for i, c in enumerate(caps) if c.role.is_finger]
        d = self.scene.link_distances(
            segments,
            arm.capsule_radii,
            T_world_object=T_world_object if self.has_camera else None,
            include_line_of_sight=self.has_camera,
            exclude_links_from_los=exclude,
            cutoff=self.safety_distance,
        )
        dist = np.array(d.distance, dtype=np.float64)
        dist[:, [i for i, c in enumerate(caps) if not c.role.moves]] = np.inf  # the base: structural contact
        k = np.argmin(dist, axis=1)
        m = np.arange(Q.shape[0])
        bad = dist[m, k] < self.safety_distance
        return bad, np.asarray(d.nearest_index)[m, k].astype(np.int64), tuple(d.sources)
