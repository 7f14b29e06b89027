"""§D: the link distances of every candidate, now and at p_1, for Eqs. (9)–(10), and the open-jaw approach.

Per robot, the candidates that reach the object now (L of its C, robots.selection.candidate_ik) are measured
at 2L configurations: holding the object now, then at the first predicted mean p_1. Their moving capsules
(every capsule but ``base_link``: its contact with the table it is mounted on is structural) are measured
against the static obstacles and the camera's line of sight (one scene query, robots.collision), and against
every other arm where it is now (one compiled pass, robots.selection.arm_distances): the other arms' bodies
with ``safety_distance``, their grippers with ``handover_safety_distance`` (two grippers on the shared cube).
A holding arm's fingers are not measured against the line of sight (they touch the object the camera looks
at). A free robot's live candidates are also measured with the jaws OPEN at their pre-grasp and grasp
configurations against the static obstacles and the line of sight, fingers included (its approach must be
made that way), in the same scene query.

Robots with the same moving capsules (radii and fingers) share one scene query and one arm pass; the
numbers are those of one robot at a time.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import CollisionConfig
from robots.collision.collision_scene import CollisionScene
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.serial_chain import ChainFrames
from robots.selection.arm_distances import arm_clearances
from robots.selection.candidate_ik import CandidateIk
from robots.selection.selection_result import RobotInput

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class ArmCapsuleSets:
    """An arm's capsules by what they are for in §D (from each capsule's ``CapsuleRole``)."""

    moving: IntArray
    """Indices of the capsules that move with the joints (all but the base): the ones measured."""
    gripper: IntArray
    """Indices of the gripper's capsules (body and fingers): ``handover_safety_distance`` to another gripper."""
    body: IntArray
    """Indices of the other capsules: ``safety_distance`` as an obstacle of the other arms."""
    finger: list[int]
    """Positions of the finger capsules within :attr:`moving` (left out of the line of sight while holding)."""

    @classmethod
    def of(cls, arm: ArmModel) -> ArmCapsuleSets:
        """The sets of ``arm``'s capsules."""
        moving = np.array([i for i, c in enumerate(arm.capsules) if c.role.moves], dtype=np.int64)
        gripper = np.array([i for i, c in enumerate(arm.capsules) if c.role.is_gripper], dtype=np.int64)
        return cls(
            moving=moving,
            gripper=gripper,
            body=np.setdiff1d(np.arange(len(arm.capsules)), gripper),
            finger=[int(np.flatnonzero(moving == i)[0]) for i, c in enumerate(arm.capsules) if c.role.is_finger],
        )


@dataclass(frozen=True, slots=True)
class CandidateDistances:
    """One robot's L live candidates after §D's queries."""

    clearance_now: Array
    """(L, c) [m] each moving capsule's distance now minus its margin (Eq. (9)'s d_act)."""
    clearance_next: Array
    """(L, c) [m] the same at p_1 (Eq. (9)'s d_next)."""
    min_distance_now_m: Array
    """(L,) [m] the smallest distance now, before the margins."""
    nearest_now: tuple[str | None, ...]
    """(L,) the nearest obstacle now: an obstacle's name, ``line_of_sight`` or a robot id; None: nothing."""
    open_clearance_m: Array | None
    """(2L,) [m] jaws open: the smallest distance to the static obstacles and the line of sight (fingers
    included) at the pre-grasp configurations, then at the grasp ones; None unless a free robot's."""


def open_approach_needed(r: RobotInput, active: RobotInput | None) -> bool:
    """Whether robot ``r``'s candidates need the open-jaw approach check (a free robot, not active)."""
    return r is not active and r.grasp is None and not r.holding


def distance_configurations(cand: CandidateIk, active: RobotInput | None) -> tuple[Array | None, Array]:
    """The configurations of §D of one robot's live candidates, and the extra rows of its forward pass.

    Returns ``(Qn (2L, 6) [rad] or None without live candidates: holding the object now, then at p_1 (where
    p_1 is unreachable, now again), extra (e, 6))``: ``extra`` = [Qn, the live pre-grasps (L, a free robot
    only: its open-jaw approach check), the measured joints (1): the robot as an obstacle of the others].
    An unreachable grasp has t'_imp = 0 and no configuration to measure (distance inf, nearest None)."""
    r, live, Q_safe, ok = cand.robot, cand.live, cand.q_safe, cand.reachable
    if not live.size:
        return None, r.q[None]
    q_act = Q_safe[:, 0]
    q_next = np.where(ok[:, 1, None], Q_safe[:, 1], q_act)
    Qn = np.concatenate([q_act[live], q_next[live]])
    pre = [Q_safe[live, -1]] if open_approach_needed(r, active) else []
    return Qn, np.concatenate([Qn, *pre, r.q[None]])


@dataclass(frozen=True, slots=True)
class _CycleCapsules:
    """A cycle's configurations and capsules, shared by the groups of :meth:`CandidateDistanceQuery.measure`."""

    Qn: Mapping[str, Array]
    """(2L, 6) [rad] per robot with live candidates: now, then at p_1."""
    robots: Mapping[str, RobotInput]
    T_means: Array
    """(k+1, 4, 4) the object's means (row 0 now)."""
    body: dict[str, tuple[Array, Array]]
    """Per robot where it is now: its body capsules' segments (c, 2, 3) [m] and radii (c,) [m]."""
    grip: dict[str, tuple[Array, Array]]
    """The same for its gripper's capsules."""
    closed: dict[str, Array]
    """(e, n_caps, 2, 3) [m] the capsules of a robot's forward pass, jaws closed on the cube."""
    opened: dict[str, Array]
    """The same, jaws open."""
    open_ids: set[str]
    """The robots whose live candidates get the open-jaw approach check."""


class CandidateDistanceQuery:
    """§D's link distances of a cell's robots (see the module docstring). Not thread-safe (the scene's)."""

    def __init__(
        self,
        arms: Mapping[str, ArmModel],
        scene: CollisionScene,
        collision: CollisionConfig,
        *,
        object_size_m: float,
    ) -> None:
        self._arms = arms
        self._scene = scene
        self._collision = collision
        self._object_size = object_size_m
        self._caps = {rid: ArmCapsuleSets.of(arm) for rid, arm in arms.items()}

    def measure(
        self,
        Qn: Mapping[str, Array],
        robots: Mapping[str, RobotInput],
        T_means: Array,
        frames_of: Mapping[str, ChainFrames],
        open_ids: set[str],
    ) -> dict[str, CandidateDistances]:
        """Link distances minus the margins, per robot id for its 2L configurations ``Qn`` (L now, then L at
        p_1), and for the robots of ``open_ids`` (free robots) the open-jaw distances at their pre-grasp
        configurations, then at their grasp configurations (Qn's first L).

        ``frames_of[robot]``: the joint frames of :func:`distance_configurations`'s extra rows (Qn when it has
        some, its pre-grasps when in ``open_ids``, its measured joints last), from the Jacobians' pass. The
        other arms' capsules are computed once per cycle.
        """
        size = self._object_size
        # every configuration of a robot's forward pass in one capsule pass per jaw width: closed on the cube
        # (its rows of Qn; its measured joints when it holds) and open (pre-grasps and grasps of a free robot;
        # its measured joints when it does not hold)
        closed: dict[str, Array] = {}
        opened: dict[str, Array] = {}
        for rid, f in frames_of.items():
            holding = robots[rid].holding
            if rid in Qn or holding:
                closed[rid] = self._arms[rid].capsule_segments_at(f, jaw_width=size)
            if rid in open_ids or not holding:
                opened[rid] = self._arms[rid].capsule_segments_at(f, jaw_width=None)
        body: dict[str, tuple[Array, Array]] = {}
        grip: dict[str, tuple[Array, Array]] = {}
        for oid, o in robots.items():  # every arm where it is now, as an obstacle of the others
            oarm = self._arms[oid]
            jaw = size if o.holding else None
            if oid in frames_of:
                seg = (closed if o.holding else opened)[oid][-1]  # the measured joints: the pass's last row
            else:
                seg = oarm.capsule_segments(o.q[None], jaw_width=jaw)[0]
            g = self._caps[oid].gripper
            b = self._caps[oid].body
            body[oid] = (seg[b], oarm.capsule_radii[b])
            grip[oid] = (seg[g], oarm.capsule_radii[g])
        groups: list[list[str]] = []  # robots whose moving capsules have the same radii and fingers
        for rid in Qn:
            radii = self._arms[rid].capsule_radii[self._caps[rid].moving]
            for members in groups:
                lead = members[0]
                if self._caps[rid].finger == self._caps[lead].finger and np.array_equal(
                    radii, self._arms[lead].capsule_radii[self._caps[lead].moving]
                ):
                    members.append(rid)
                    break
            else:
                groups.append([rid])
        cycle = _CycleCapsules(Qn, robots, T_means, body, grip, closed, opened, open_ids)
        out: dict[str, CandidateDistances] = {}
        for members in groups:
            out.update(self._group(members, cycle))
        return out

    def _group(self, members: list[str], cycle: _CycleCapsules) -> dict[str, CandidateDistances]:
        """:meth:`measure` of robots with the same moving capsules, in one scene and one arm pass."""
        m = self._collision
        Qn, robots, T_means, open_ids = cycle.Qn, cycle.robots, cycle.T_means, cycle.open_ids
        body, grip, closed, opened = cycle.body, cycle.grip, cycle.closed, cycle.opened
        lead = members[0]
        radii = self._arms[lead].capsule_radii[self._caps[lead].moving]
        segs, open_segs, open_members = [], [], []
        for rid in members:
            C = Qn[rid].shape[0] // 2
            mv = self._caps[rid].moving
            segs.append(closed[rid][: 2 * C, mv])
            if rid in open_ids:  # gripper open: the pre-grasp configurations, then the grasp ones (Qn's first C)
                S_o = opened[rid][: 3 * C, mv]
                open_segs.append(np.concatenate([S_o[2 * C :], S_o[:C]]))
                open_members.append(rid)
        n_open = sum(s.shape[0] for s in open_segs)
        S = np.concatenate(segs + open_segs)
        sizes = [Qn[rid].shape[0] for rid in members]
        n_closed = sum(sizes)
        owner = np.repeat(np.arange(len(members)), sizes)  # (n,) index into members of each configuration
        T_object = np.concatenate(
            [np.stack([T_means[0]] * (n // 2) + [T_means[1]] * (n // 2)) for n in sizes]
            + [np.broadcast_to(T_means[0], (n_open, 4, 4))]
        )  # (n + n_open, 4, 4): now, then at p_1; the open-jaw rows now
        # the scene query: static obstacles and the line of sight, every row (the open-jaw rows see only those,
        # fingers included); the other arms are measured below, with their grippers, in one capsule pass
        open_rows = np.concatenate([np.zeros(n_closed, dtype=bool), np.ones(n_open, dtype=bool)])
        ld = self._scene.link_distances(
            S,
            radii,
            T_world_object=T_object,
            exclude_links_from_los=self._caps[lead].finger,
            exclude_links_from_los_rows=~open_rows,
        )
        open_min = ld.distance[n_closed:].min(axis=1)
        open_d: dict[str, Array] = {}
        start = 0
        for rid, S_o in zip(open_members, open_segs, strict=True):
            open_d[rid] = open_min[start : start + S_o.shape[0]]
            start += S_o.shape[0]
        # every arm's body (safety margin) and gripper (handover margin) capsules against the closed-jaw rows,
        # each robot's own left out, in one compiled pass (robots.selection.arm_distances); the nearest is the
        # scene's unless an arm's body is strictly closer (as in one scene query with the arms as "others", up
        # to exact ties between an arm and a coal obstacle), or another arm's gripper closer still
        oids = list(robots)
        n_b = sum(body[oid][1].shape[0] for oid in oids)
        o_seg = np.concatenate([body[oid][0] for oid in oids] + [grip[oid][0] for oid in oids])
        o_rad = np.concatenate([body[oid][1] for oid in oids] + [grip[oid][1] for oid in oids])
        col_robot = np.concatenate(
            [np.full(body[oid][1].shape[0], i) for i, oid in enumerate(oids)]
            + [np.full(grip[oid][1].shape[0], i) for i, oid in enumerate(oids)]
        )
        row_robot = np.array([oids.index(rid) for rid in members])[owner]  # (n,) index into oids
        ac = arm_clearances(
            S[:n_closed],
            radii,
            o_seg,
            o_rad,
            col_robot,
            n_b,
            row_robot,
            ld.distance[:n_closed],
            safety_distance=m.safety_distance,
            handover_safety_distance=m.handover_safety_distance,
        )
        sources = (*ld.sources, "")  # nearest_index −1: nothing in the cell
        out: dict[str, CandidateDistances] = {}
        start = 0
        for rid, n in zip(members, sizes, strict=True):
            C = n // 2
            now, nxt = slice(start, start + C), slice(start + C, start + n)
            nearest = []
            for i in range(start, start + C):
                j = int(ac.nearest_link[i])
                who = int(ac.nearest_robot[i, j])
                nearest.append((oids[who] if who >= 0 else sources[int(ld.nearest_index[i, j])]) or None)
            out[rid] = CandidateDistances(
                clearance_now=ac.clearance[now],
                clearance_next=ac.clearance[nxt],
                min_distance_now_m=ac.min_distance[now],
                nearest_now=tuple(nearest),
                open_clearance_m=open_d.get(rid),
            )
            start += n
        return out
