"""Every README guarantee, checked on every command tick of a simulated session, independently of the guard.

:class:`GuaranteeChecker` reads what the arms were told and what they did (each simulated arm's command being
tracked, its measured joints, its gripper) after each :meth:`SimulatedSession.step` and recomputes, with its own
:class:`~robots.collision.collision_scene.CollisionScene` and :func:`capsule_pair_distances`, never through
the command guard:

- ``joint_limit``: a command outside the URDF's position limits ``q_lower ≤ q ≤ q_upper`` [rad];
- ``joint_speed``: a command step above ``v_max · T_c`` on some joint [rad] (consecutive commands);
- ``joint_acceleration``: a command whose joint velocity (its step over T_c) differs from the previous
  command's by more than ``a_max · T_c`` on some joint [rad/s] (three consecutive commands);
- ``clearance``: a link capsule closer than ``safety_distance`` to a static obstacle or the camera's line of
  sight, and getting closer (the guard lets an arm already inside a margin move away; the fingers of an arm
  holding the object are not checked against the line of sight, they touch the object the camera looks at);
- ``arm_clearance``: two arms' capsules closer than ``safety_distance`` (gripper–gripper pairs of the two
  arms of a running transfer: ``handover_safety_distance``), and getting closer;
- ``released_unheld``: a gripper told to open while no other arm's gripper reports closed on the object;
- ``dropped``: a tick at which no gripper reports closed with its tool on a grasp of the object;
- ``drift``: a holding gripper (reports closed, the controller counts it a holder) whose tool is off the
  object's grasp by more than ``DRIFT_M`` / ``DRIFT_RAD`` (forward kinematics of the command the arm tracks:
  two holders pulling the cube apart, or an object pose that is not where its gripper is).

The result is a count per kind, the first few violations with their time and numbers, and the smallest
clearances seen.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from robots.collision.collision_scene import CollisionScene
from robots.collision.segment_distance import capsule_pair_distances
from robots.geometry.se3 import pose_error
from robots.kinematics.capsule_role import CapsuleRole
from robots.kinematics.cube_grasps import object_grasps
from server.backends.arm_backend import GripperState
from server.backends.timed_gripper import TimedGripper

if TYPE_CHECKING:
    from server.backends.sim_backend import SimBackend
    from server.simulation.simulated_session import SimulatedSession

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

DRIFT_M = 0.001
"""A holding gripper's tool farther than this from its grasp on the object is a drift [m]."""
DRIFT_RAD = 0.01
"""... or rotated more than this from it [rad]."""
LIMIT_TOL_RAD = 1e-9
"""Rounding allowed on the position and speed limits [rad] (the guard's own tolerance is of this order)."""
SPEED_CHANGE_TOL_RAD = 1e-6
"""Rounding allowed on a speed change [rad] per T_c (the guard's ``speed_tolerance_rad``)."""
CLEARANCE_TOL_M = 1e-4
"""A recomputed distance below its margin by less than this is rounding, not a violation [m]."""
APPROACH_TOL_M = 1e-7
"""A pair inside its margin that shrinks by less than this is not getting closer [m] (the guard's rule)."""
KEPT_VIOLATIONS = 20
"""Violations kept with their details (all are counted)."""


@dataclass(frozen=True)
class Violation:
    """One broken guarantee at one tick."""

    time_s: float
    """Simulated time since the session's start [s]."""
    kind: str
    """``joint_limit``, ``joint_speed``, ``joint_acceleration``, ``clearance``, ``arm_clearance``,
    ``released_unheld``, ``dropped``, ``drift`` (see the module)."""
    robot_id: str
    detail: str


@dataclass
class CheckReport:
    """What the checker saw over a session."""

    ticks: int = 0
    counts: Counter[str] = field(default_factory=Counter)
    """Violations per kind."""
    violations: list[Violation] = field(default_factory=list)
    """The first ``KEPT_VIOLATIONS``."""
    min_clearance_m: float = float("inf")
    """Smallest distance of a moving link (the base's capsule excluded) to a static obstacle or the line of
    sight (a holder's fingers not against the line of sight) [m]."""
    min_arm_arm_m: float = float("inf")
    """Smallest capsule distance between two arms, outside a transfer's gripper–gripper pairs [m]."""
    min_handover_m: float = float("inf")
    """Smallest gripper–gripper distance of the two arms of a transfer [m]."""

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def summary(self) -> str:
        if not self.counts:
            return "0"
        return ", ".join(f"{n} {kind}" for kind, n in sorted(self.counts.items()))


def _commanded_closed(backend: SimBackend) -> bool:
    """What the arm's gripper was last told (True: close)."""
    gripper = backend.gripper
    assert isinstance(gripper, TimedGripper)
    return gripper.commanded_closed


class GuaranteeChecker:
    """Checks one :class:`SimulatedSession` tick by tick; call :meth:`observe` after every ``step()``."""

    def __init__(self, session: SimulatedSession) -> None:
        svc = session.service
        assert svc.core is not None
        self._session = session
        self._cell = session.cell
        self._arms = svc.core.arms
        self._scene = CollisionScene(session.cell)  # its own scene: no state shared with the guard's
        col = session.cell.method.collision
        self._safety_m = col.safety_distance
        self._handover_m = col.handover_safety_distance
        self._T_object_tool = object_grasps(session.cell.object)
        self._tc = session.comm_period_s
        self._fingers = {
            rid: [i for i, c in enumerate(arm.capsules) if c.role is CapsuleRole.FINGER]
            for rid, arm in self._arms.items()
        }
        self._moving = {rid: np.array([c.role.moves for c in arm.capsules]) for rid, arm in self._arms.items()}
        """Capsules that move (the base's sits where the cell put it: not a clearance the service keeps)."""
        self._grippers = {
            rid: np.array([c.role.is_gripper for c in arm.capsules]) for rid, arm in self._arms.items()
        }
        self._prev_q: dict[str, Array] = {rid: b.q_command for rid, b in session.backends.items()}
        self._prev_v: dict[str, Array] = {rid: np.zeros(6) for rid in session.backends}
        self._prev_closed: dict[str, bool] = {rid: _commanded_closed(b) for rid, b in session.backends.items()}
        self._prev_obstacle: dict[str, Array] = {}
        self._prev_pairs: dict[tuple[str, str], Array] = {}
        self.report = CheckReport()
        self._measure_clearances(flag=False)  # where the arms start: a pair already inside may only recede

    def _flag(self, kind: str, robot_id: str, detail: str) -> None:
        self.report.counts[kind] += 1
        if len(self.report.violations) < KEPT_VIOLATIONS:
            v = Violation(self._session.now_s, kind, robot_id, detail)
            self.report.violations.append(v)
            logger.warning("guarantee broken at %.2f s: %s %s: %s", v.time_s, kind, robot_id, detail)

    def observe(self) -> None:
        """Check the tick that just ran."""
        session = self._session
        svc = session.service
        self.report.ticks += 1
        T_object = np.asarray(svc.T_world_object, dtype=np.float64)
        q_cmd = {rid: b.q_command for rid, b in session.backends.items()}
        states = {rid: b.gripper.state for rid, b in session.backends.items()}
        closed_now = {rid: _commanded_closed(b) for rid, b in session.backends.items()}
        holders = self._holders()
        for rid, q in q_cmd.items():
            arm = self._arms[rid]
            # limits and speed of what the arm was told
            bad = np.flatnonzero((q < arm.q_lower - LIMIT_TOL_RAD) | (q > arm.q_upper + LIMIT_TOL_RAD))
            if bad.size:
                j = int(bad[0])
                self._flag("joint_limit", rid, f"J{j + 1} = {q[j]:.4f} rad")
            if svc.held:
                # a latched hold sends no joint command: the backend's STOP brakes the arm (the sim's to the end
                # of its stop at a_max, set as its command); speeds and accelerations count again from rest
                self._prev_v[rid] = np.zeros(6)
                continue
            step = np.abs(q - self._prev_q[rid])
            over = np.flatnonzero(step > arm.v_max * self._tc + LIMIT_TOL_RAD)
            if over.size:
                j = int(over[0])
                self._flag("joint_speed", rid, f"J{j + 1} step {step[j]:.5f} > {arm.v_max[j] * self._tc:.5f} rad")
            v = (q - self._prev_q[rid]) / self._tc
            a_max = getattr(arm, "a_max", None)
            if a_max is not None:
                dv = np.abs(v - self._prev_v[rid])
                over_a = np.flatnonzero(dv > np.asarray(a_max) * self._tc + SPEED_CHANGE_TOL_RAD / self._tc)
                if over_a.size:
                    j = int(over_a[0])
                    self._flag(
                        "joint_acceleration",
                        rid,
                        f"J{j + 1} speed change {dv[j]:.4f} > {a_max[j] * self._tc:.4f} rad/s per T_c",
                    )
            self._prev_v[rid] = v
        self._measure_clearances(flag=True)
        # the object: held by a closed gripper on it at every tick, released only into another's hold
        on_object = {rid: self._grasp_error(rid, T_object) for rid in q_cmd}
        gripping = {
            rid
            for rid, (dp, dr) in on_object.items()
            if states[rid] is GripperState.CLOSED and dp <= DRIFT_M and dr <= DRIFT_RAD
        }
        if not gripping:
            self._flag("dropped", "-", "no gripper reports closed on the object")
        for rid in q_cmd:
            if self._prev_closed[rid] and not closed_now[rid] and not (gripping - {rid}):
                self._flag("released_unheld", rid, "told to open while no other gripper holds the object")
            if rid in holders and states[rid] is GripperState.CLOSED:
                dp, dr = on_object[rid]
                if dp > DRIFT_M or dr > DRIFT_RAD:
                    self._flag("drift", rid, f"tool {1000 * dp:.2f} mm / {np.degrees(dr):.2f} deg off its grasp")
        self._prev_q = q_cmd
        self._prev_closed = closed_now

    def _measure_clearances(self, *, flag: bool) -> None:
        """The arms' commanded capsules against the obstacles, the line of sight and each other (see module);
        ``flag``: count the violations (False: only remember the distances, at the start)."""
        session = self._session
        svc = session.service
        out = svc.last_output
        T_object = np.asarray(svc.T_world_object, dtype=np.float64)
        q_cmd = {rid: b.q_command for rid, b in session.backends.items()}
        holders = self._holders()
        transfer = getattr(out, "transfer", None)
        phase = str(getattr(transfer, "phase", "none"))
        transfer_ids = (
            frozenset(x for x in (getattr(transfer, "from_id", None), getattr(transfer, "to_id", None)) if x)
            if phase != "none"
            else frozenset()
        )
        segments = {
            rid: self._arms[rid].capsule_segments(
                q[None], jaw_width=self._cell.object.size if rid in holders else None
            )[0]
            for rid, q in q_cmd.items()
        }
        # static obstacles and the camera's line of sight
        for rid, seg in segments.items():
            arm = self._arms[rid]
            d = np.asarray(
                self._scene.link_distances(
                    seg[None],
                    arm.capsule_radii,
                    T_world_object=T_object,
                    exclude_links_from_los=self._fingers[rid] if rid in holders else (),
                ).distance[0]
            )
            prev = self._prev_obstacle.get(rid)
            inside = d < self._safety_m - CLEARANCE_TOL_M
            closer = inside if prev is None else inside & (d < prev - APPROACH_TOL_M)
            if flag and closer.any():
                i = int(np.flatnonzero(closer)[0])
                self._flag("clearance", rid, f"{arm.capsules[i].name} {1000 * d[i]:.1f} mm, getting closer")
            self._prev_obstacle[rid] = d
            moving = self._moving[rid]
            self.report.min_clearance_m = min(self.report.min_clearance_m, float(d[moving].min()))
        # arm against arm
        ids = sorted(segments)
        for a_i, a in enumerate(ids):
            for b in ids[a_i + 1 :]:
                D = capsule_pair_distances(
                    segments[a], self._arms[a].capsule_radii, segments[b], self._arms[b].capsule_radii
                )
                both = {a, b} <= transfer_ids
                handover = np.outer(self._grippers[a], self._grippers[b]) & both
                margins = np.where(handover, self._handover_m, self._safety_m)
                prev_d = self._prev_pairs.get((a, b))
                inside = margins - CLEARANCE_TOL_M > D
                closer = inside if prev_d is None else inside & (prev_d - APPROACH_TOL_M > D)
                if flag and closer.any():
                    i, j = (int(x[0]) for x in np.nonzero(closer))
                    self._flag(
                        "arm_clearance",
                        f"{a}/{b}",
                        f"{self._arms[a].capsules[i].name}–{self._arms[b].capsules[j].name} "
                        f"{1000 * D[i, j]:.1f} mm < {1000 * margins[i, j]:.0f} mm, getting closer",
                    )
                self._prev_pairs[(a, b)] = D
                if (~handover).any():
                    self.report.min_arm_arm_m = min(self.report.min_arm_arm_m, float(D[~handover].min()))
                if handover.any():
                    self.report.min_handover_m = min(self.report.min_handover_m, float(D[handover].min()))

    def _holders(self) -> frozenset[str]:
        """The controller's holders (before the first tick: the cell's initial holder)."""
        out = self._session.service.last_output
        if out is None:
            return frozenset({self._cell.object.initial_holder or self._cell.robots[0].id})
        return frozenset(out.holders)

    def _grasp_error(self, robot_id: str, T_world_object: Array) -> tuple[float, float]:
        """(distance [m], angle [rad]) of the arm's tool from the nearest grasp of the object, at the command the
        arm tracks (the object's pose is that of the holder's command: the measured joints are one tick behind
        it by construction)."""
        T_tool = self._arms[robot_id].tool_pose(self._session.backends[robot_id].q_command)
        dp, dr = pose_error(T_world_object @ self._T_object_tool, T_tool)
        score = np.asarray(dp) / DRIFT_M + np.asarray(dr) / DRIFT_RAD
        g = int(np.argmin(score))
        return float(np.asarray(dp)[g]), float(np.asarray(dr)[g])


__all__ = ["CheckReport", "GuaranteeChecker", "Violation"]
