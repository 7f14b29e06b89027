"""The command guard in front of every backend: no command outside the limits, above the speed limits, or into
a collision the service can see.

Every joint command the controller produces passes :meth:`CommandGuard.check` before it reaches a backend. A
refused command is replaced by the last accepted one (the arm holds), the reason is returned and logged
(once per robot until the reason changes: a held arm is refused every tick). The
guard never "fixes" a command: callers step within the limits
(:func:`robots.planning.joint_motion.joint_step`) and a command that does not is a bug worth refusing loudly.

Checks, in order (the first failure is the reason):

1. shape (6,) and finite;
2. position limits ``q_lower ≤ q ≤ q_upper`` [rad];
3. speed: ``|q_new − q_last| ≤ v_max·T_c + tolerance`` per joint [rad]; acceleration: the command's joint
   velocity ``(q_new − q_last)/T_c`` differs from the last command's ``v_last`` by at most ``a_max·T_c``
   per joint (:mod:`robots.planning.joint_acceleration`);
4. static obstacles and the camera's line of sight (§III-D: the occlusion of Fig. 1 is a collision with that
   volume): every capsule at least ``safety_distance`` away. The fingers of an arm holding the object are
   excluded from the line of sight (they touch the object the camera looks at);
5. the other arms: every capsule pair at least ``safety_distance`` apart, except gripper–gripper pairs of two
   arms both engaged in a transfer (two grippers on the shared cube), which use ``handover_safety_distance``.

6. the braking path: the arm must be able to brake to rest from ``q_new`` at its acceleration limits (the
   synchronised stop of :func:`~robots.planning.joint_acceleration.braking_path`), and every configuration
   of that stop must pass checks 2, 4 and 5 too (the other arms where they are commanded this tick, the
   object's line of sight where the object is now). So an accepted command always leaves a safe stop.

Checks 4–5 let an arm that is already inside a margin move away from it: a pair inside its margin refuses the
command only if the command brings that pair closer than it was at ``q_last`` (otherwise an arm that starts,
or is pushed, inside a margin could never leave it).

A refused command is replaced by the first step of the braking path of the last accepted command (``q_last``
with ``v_last``): the arm decelerates at its limits along the stop checked when that command was accepted (it
stops dead only when it can within one period: at rest, or with acceleration limits off).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping, Sequence, Set
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, overload

import numpy as np
import numpy.typing as npt

from robots.collision.segment_distance import capsule_pair_distances
from robots.planning.joint_acceleration import braking_path, braking_step

if TYPE_CHECKING:
    from config.schema import CellConfig
    from robots.collision.collision_scene import CollisionScene
    from robots.kinematics.arm_model import ArmModel

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

logger = logging.getLogger(__name__)

SWEEP_STEP_RAD = 0.03
"""Largest joint step between two configurations the guard checks along one command step [rad]."""

_SEGMENT_CACHE_SIZE = 64
"""Capsule axes memoised per (robot, jaw width, exact q): a few ticks' worth of configurations."""

_APPROACH_EPS_M = 1e-7
"""A pair inside its margin may keep its distance or grow it; shrinking by more than this is refused [m]."""


_BOX_GAP_SLACK_M = 1e-6
"""Two arms whose bounding boxes are this much farther apart than the margin are not measured pair by pair."""


def _pair_box_gaps(segments_a: Array, radii_a: Array, segments_b: Array, radii_b: Array) -> Array:
    """(ca, cb) lower bounds [m] of the capsule-pair distances of two arms: the gaps between the axis-aligned
    boxes around each capsule (segments (c, 2, 3) [m], radii (c,) [m]), 0 where two boxes overlap."""
    lo_a = (segments_a.min(axis=1) - radii_a[:, None])[:, None]
    hi_a = (segments_a.max(axis=1) + radii_a[:, None])[:, None]
    lo_b = (segments_b.min(axis=1) - radii_b[:, None])[None]
    hi_b = (segments_b.max(axis=1) + radii_b[:, None])[None]
    gap = np.maximum(np.maximum(lo_b - hi_a, lo_a - hi_b), 0.0)  # (ca, cb, 3) per axis
    return np.asarray(np.sqrt((gap * gap).sum(axis=-1)), dtype=np.float64)


def _pair_distances(
    segments_a: Array,
    radii_a: Array,
    segments_b: Array,
    radii_b: Array,
    pairs: tuple[IntArray, ...] | None,
) -> Array:
    """(ca, cb) :func:`capsule_pair_distances`, only at ``pairs`` (rows, columns) (inf elsewhere; None: all).
    The formula is element-wise, so a pair's distance is the same bits measured alone or with all."""
    if pairs is None:
        return capsule_pair_distances(segments_a, radii_a, segments_b, radii_b)
    i, j = pairs
    return capsule_pair_distances(segments_a, radii_a, segments_b, radii_b, pairs=(i, j))


@dataclass(frozen=True)
class GuardVerdict:
    """What the guard decided about one joint command."""

    accepted: bool
    """The command may be sent."""
    q_command: Array
    """(6,) what to send [rad]: ``q_new`` when accepted; when refused, the first braking step from
    ``q_last_command`` (``q_last_command`` itself for an arm at rest or without acceleration limits)."""
    reason: str | None = None
    """Why it was refused, for the operator (None when accepted)."""
    min_distance_m: float = float("inf")
    """Smallest capsule distance found at ``q_new`` [m] (inf when no collision check ran)."""
    nearest: str | None = None
    """What that distance is to (obstacle name, ``line_of_sight``, ``R2:link_3``)."""
    details: dict[str, float] = field(default_factory=dict)
    """Numbers behind a refusal (joint value, limit, step), for logs and tests."""


class _NearestNames(Sequence[str]):
    """The names of what each capsule is nearest to (a scene query's row), resolved when one is read."""

    def __init__(self, index: npt.NDArray[np.int64], sources: tuple[str, ...]) -> None:
        self._index = index
        self._sources = sources

    def __len__(self) -> int:
        return len(self._index)

    @overload
    def __getitem__(self, k: int) -> str: ...
    @overload
    def __getitem__(self, k: slice) -> list[str]: ...
    def __getitem__(self, k: int | slice) -> str | list[str]:
        if isinstance(k, slice):
            return [self[i] for i in range(len(self))[k]]
        i = int(self._index[k])
        return "" if i < 0 else self._sources[i]


def _capsule_names(arm: ArmModel) -> list[str]:
    return [c if isinstance(c, str) else str(c.name) for c in arm.capsules]


class CommandGuard:
    """Checks every joint command of every arm of the cell against limits, speeds and the collision scene.

    Args:
        arms: the cell's arm models by robot id.
        scene: static obstacles and the camera's line of sight; None checks arms against each other only.
        comm_period_s: T_c [s], the time between two commands of one arm.
        safety_distance: smallest capsule distance allowed to obstacles, the line of sight, other arms [m].
        handover_safety_distance: between two grippers on the shared cube during a transfer [m].
        speed_tolerance_rad: slack on ``v_max·T_c`` for rounding [rad] (not a licence to overspeed).
        object_size: edge of the cube [m]; a holder's fingers are checked at this jaw width (None: open).
    """

    def __init__(
        self,
        arms: Mapping[str, ArmModel],
        scene: CollisionScene | None,
        *,
        comm_period_s: float,
        safety_distance: float,
        handover_safety_distance: float,
        speed_tolerance_rad: float = 1e-6,
        object_size: float | None = None,
    ) -> None:
        if not comm_period_s > 0.0:
            raise ValueError(f"comm_period_s must be positive [s], got {comm_period_s}")
        if safety_distance < 0.0 or handover_safety_distance < 0.0:
            raise ValueError("safety distances must be non-negative [m]")
        self._arms = dict(arms)
        self._scene = scene
        self.comm_period_s = float(comm_period_s)
        self.safety_distance = float(safety_distance)
        self.handover_safety_distance = float(handover_safety_distance)
        self.speed_tolerance_rad = float(speed_tolerance_rad)
        self.object_size = object_size
        self._names = {rid: _capsule_names(a) for rid, a in self._arms.items()}
        self._last_logged: dict[str, str | None] = {}
        self._segment_cache: dict[tuple[str, float | None, bytes], Array] = {}
        self._margins: dict[tuple[str, str, bool], Array] = {}
        self._gripper_mask = {
            rid: np.array([c.role.is_gripper for c in a.capsules], dtype=bool) for rid, a in self._arms.items()
        }
        self._finger_indices = {
            rid: [i for i, c in enumerate(a.capsules) if c.role.is_finger] for rid, a in self._arms.items()
        }

    @classmethod
    def for_cell(
        cls,
        cell: CellConfig,
        arms: Mapping[str, ArmModel],
        scene: CollisionScene | None,
        *,
        comm_period_s: float | None = None,
    ) -> CommandGuard:
        """The guard of ``cell``: its safety and handover margins, its object's size and its T_c
        (``comm_period_s`` [s] overrides T_c)."""
        c = cell.method.collision
        return cls(
            arms,
            scene,
            comm_period_s=cell.method.timing.comm_period_s if comm_period_s is None else comm_period_s,
            safety_distance=c.safety_distance,
            handover_safety_distance=c.handover_safety_distance,
            object_size=cell.object.size,
        )

    # ------------------------------------------------------------------------------------------------------

    def check(
        self,
        robot_id: str,
        q_last_command: npt.ArrayLike,
        q_new: npt.ArrayLike,
        *,
        q_others: Mapping[str, npt.ArrayLike],
        T_world_object: npt.ArrayLike | None,
        holder_ids: Set[str],
        transfer_ids: Set[str] = frozenset(),
        v_last: npt.ArrayLike | None = None,
        braking: npt.ArrayLike | None = None,
        log: bool = True,
        report_distance: bool = True,
    ) -> GuardVerdict:
        """Accept ``q_new`` for ``robot_id`` or refuse it (then ``q_command`` is the first braking step from
        ``q_last_command``).

        Args:
            robot_id: the arm commanded.
            q_last_command: (6,) its last accepted command [rad] (where it is going now).
            q_new: (6,) the proposed next command [rad].
            v_last: (6,) the commanded joint velocity of ``q_last_command`` [rad/s] (its step over T_c);
                None: the arm is at rest.
            braking: (n, 6) the stop to check from ``q_new`` [rad] when the caller brakes this arm with others
                (:func:`~robots.planning.joint_acceleration.coupled_braking_paths`); None: its own
                synchronised stop.
            q_others: the other arms' commands at this tick (6,) [rad] by id; arms missing are not checked.
            T_world_object: (4, 4) the object's pose (the line of sight ends there), None without an object.
            holder_ids: arms holding the object (or closing on it): their fingers may touch it and are not
                checked against the line of sight, and their fingers are at the cube's width.
            transfer_ids: the two arms of a running handover: their grippers use the handover margin.
            log: log a refusal (once per robot until its reason changes); False for trial checks of a caller
                that searches for a feasible step and reports the outcome itself.
            report_distance: measure :attr:`GuardVerdict.min_distance_m` / ``nearest`` for every command.
                False (the controller's own calls, which only use the decision): a command equal to
                ``q_last_command`` (an arm standing still) skips checks 4–5, which cannot refuse it: they
                refuse only a pair that the step brings closer, and a zero step moves no capsule (the other
                arms are measured at their commands of this tick on both ends). Its verdict reports no
                distance (inf), and any other verdict's distance is exact only below the safety distance.
        """
        verdict = self._check(
            robot_id,
            q_last_command,
            q_new,
            q_others,
            T_world_object,
            holder_ids,
            transfer_ids,
            report_distance,
            v_last,
            braking,
        )
        if log:
            if not verdict.accepted and verdict.reason != self._last_logged.get(robot_id):
                logger.warning("guard refused a command: %s", verdict.reason)
            self._last_logged[robot_id] = verdict.reason
        return verdict

    def _check(
        self,
        robot_id: str,
        q_last_command: npt.ArrayLike,
        q_new: npt.ArrayLike,
        q_others: Mapping[str, npt.ArrayLike],
        T_world_object: npt.ArrayLike | None,
        holder_ids: Set[str],
        transfer_ids: Set[str],
        report_distance: bool = True,
        v_last_like: npt.ArrayLike | None = None,
        braking_like: npt.ArrayLike | None = None,
    ) -> GuardVerdict:
        arm = self._arms.get(robot_id)
        if arm is None:
            raise KeyError(f"unknown robot {robot_id!r}; the guard knows {sorted(self._arms)}")
        q_last = np.asarray(q_last_command, dtype=np.float64).reshape(-1).copy()
        if q_last.shape != (6,) or not np.all(np.isfinite(q_last)):
            raise ValueError(f"{robot_id}: q_last_command must be 6 finite joints [rad], got {q_last}")
        v_last = np.zeros(6) if v_last_like is None else np.asarray(v_last_like, dtype=np.float64).reshape(-1)
        if v_last.shape != (6,) or not np.all(np.isfinite(v_last)):
            raise ValueError(f"{robot_id}: v_last must be 6 finite joint velocities [rad/s], got {v_last}")
        a_max = self._a_max(robot_id)
        # what a refusal sends: the next step of the stop checked when q_last was accepted
        q_hold = braking_step(q_last, v_last, a_max, self.comm_period_s)

        q = np.asarray(q_new, dtype=np.float64)
        if q.shape != (6,):
            return self._refuse(robot_id, q_hold, f"joint command has shape {q.shape}, expected (6,)")
        if not np.all(np.isfinite(q)):
            bad = [i + 1 for i in range(6) if not np.isfinite(q[i])]
            return self._refuse(robot_id, q_hold, f"non-finite joint command (J{bad[0]} = {q[bad[0] - 1]})")

        # 2. position limits
        below = q < arm.q_lower
        above = q > arm.q_upper
        if below.any() or above.any():
            j = int(np.flatnonzero(below | above)[0])
            return self._refuse(
                robot_id,
                q_hold,
                f"J{j + 1} = {q[j]:.4f} rad outside its limits [{arm.q_lower[j]:.4f}, {arm.q_upper[j]:.4f}]",
                details={"joint": j + 1, "value": float(q[j])},
            )

        # 3. speed: at most v_max·T_c per period
        step = np.abs(q - q_last)
        reach = np.asarray(arm.v_max) * self.comm_period_s
        over = step > reach + self.speed_tolerance_rad
        if over.any():
            j = int(np.argmax(step / reach))
            return self._refuse(
                robot_id,
                q_hold,
                f"J{j + 1} step {step[j]:.4f} rad above its speed limit {reach[j]:.4f} rad per "
                f"{self.comm_period_s * 1e3:.0f} ms ({arm.v_max[j]:.3f} rad/s)",
                details={"joint": j + 1, "step": float(step[j]), "reach": float(reach[j])},
            )
        # 3b. acceleration: the command's velocity at most a_max·T_c from the last one's
        v_new = (q - q_last) / self.comm_period_s
        dv = np.abs(v_new - v_last)
        dv_max = a_max * self.comm_period_s
        over_a = dv > dv_max + self.speed_tolerance_rad / self.comm_period_s
        if over_a.any():
            j = int(np.argmax(dv / dv_max))
            return self._refuse(
                robot_id,
                q_hold,
                f"J{j + 1} speed change {dv[j]:.3f} rad/s above its acceleration limit {dv_max[j]:.3f} rad/s per "
                f"{self.comm_period_s * 1e3:.0f} ms ({a_max[j]:.1f} rad/s²)",
                details={"joint": j + 1, "speed_change": float(dv[j]), "limit": float(dv_max[j])},
            )
        # 6 (limits). the stop from q at a_max must stay within the position limits
        brake = (
            braking_path(q, v_new, a_max, self.comm_period_s)
            if braking_like is None
            else np.asarray(braking_like, dtype=np.float64).reshape(-1, 6)
        )
        if brake.shape[0]:
            out = (brake < arm.q_lower) | (brake > arm.q_upper)
            if out.any():
                k, j = (int(x) for x in np.argwhere(out)[0])
                return self._refuse(
                    robot_id,
                    q_hold,
                    f"braking path: J{j + 1} would reach {brake[k, j]:.4f} rad outside its limits "
                    f"[{arm.q_lower[j]:.4f}, {arm.q_upper[j]:.4f}] before it stops",
                    details={"joint": j + 1, "value": float(brake[k, j])},
                )

        if not report_distance and q.tobytes() == q_last.tobytes():
            return GuardVerdict(True, q.copy(), None)  # a zero step: checks 4–5 cannot refuse it (see check)

        # 4–5. collisions along the step, not only at its end: the arm moves on the straight joint line from
        # q_last to q during the period, and a fast step (J1 at full speed: 0.09 rad, 5 cm at the flange) could
        # cut through a margin that both end points respect. Checked at sub-steps of ≤ SWEEP_STEP_RAD.
        # 6. then along the braking path from q (the same sub-steps), so that a stop from q is clear too.
        sweep = [q_last]
        n_step = 0
        ends = [q, *brake]
        for a, b in zip([q_last, *ends[:-1]], ends, strict=True):
            n_sub = max(1, math.ceil(float(np.max(np.abs(b - a))) / SWEEP_STEP_RAD - 1e-9))
            sweep += [b if k == n_sub else a + (k / n_sub) * (b - a) for k in range(1, n_sub + 1)]
            if n_step == 0:
                n_step = len(sweep) - 1  # sub-steps of the command's own step
        n_sub = len(sweep) - 1
        # several sub-steps: their capsules in one forward pass, their obstacle distances in one scene query
        memo = None
        if n_sub > 1:  # exact where check 4 looks (see _check_collisions' cutoffs)
            cutoff = np.inf if report_distance else self.safety_distance + 2.0 * _APPROACH_EPS_M
            memo = self._sweep_obstacle_distances(robot_id, sweep, T_world_object, holder_ids, cutoff=cutoff)
        q_prev = q_last
        verdict: GuardVerdict | None = None
        step_verdict: GuardVerdict | None = None
        for k in range(1, n_sub + 1):
            q_k = sweep[k]
            verdict = self._check_collisions(
                robot_id,
                q_prev,
                q_k,
                q_others=q_others,
                T_world_object=T_world_object,
                holder_ids=holder_ids,
                transfer_ids=transfer_ids,
                report_distance=report_distance,
                obstacle_memo=memo,
            )
            if not verdict.accepted:
                reason = verdict.reason or ""
                if k > n_step:  # on the stop, not on the step itself
                    reason = reason.replace(f"{robot_id}: ", f"{robot_id}: braking path: ", 1)
                return dataclasses.replace(verdict, q_command=q_hold.copy(), reason=reason)
            if k == n_step:
                step_verdict = verdict
            q_prev = q_k
        assert step_verdict is not None
        # the distance reported is the command's own (the braking path only decides)
        return dataclasses.replace(step_verdict, q_command=q.copy())

    # ------------------------------------------------------------------------------------------------------

    def line_of_sight_clear_of_others(
        self,
        q_others: Mapping[str, npt.ArrayLike],
        *,
        T_world_object_from: npt.ArrayLike,
        T_world_object_to: npt.ArrayLike,
        holder_ids: Set[str],
    ) -> str | None:
        """None when moving the object from ``T_world_object_from`` to ``T_world_object_to`` (4, 4) keeps every arm
        that does not move with it (``q_others``: robot id → (6,) [rad]) out of the camera's line of sight's
        margin, or no closer to it than before; else why not.

        The line of sight runs from the camera to the object, so the holder's command moves it: an idle arm
        that stands still can end up inside the view's margin without any command of its own. The guard's
        per-arm check cannot see that (it measures the commanded arm), so the coupled step asks this too."""
        if self._scene is None or not q_others:
            return None
        T_from = np.asarray(T_world_object_from, dtype=np.float64)
        T_to = np.asarray(T_world_object_to, dtype=np.float64)
        cutoff = self.safety_distance + 2.0 * _APPROACH_EPS_M
        for robot_id, q in q_others.items():
            segments = self._segments(robot_id, np.asarray(q, dtype=np.float64), holder_ids)
            d_to, what = self._obstacle_distances(robot_id, segments, T_to, holder_ids, cutoff=cutoff)
            inside = d_to < self.safety_distance
            if not inside.any():
                continue
            d_from, _ = self._obstacle_distances(robot_id, segments, T_from, holder_ids, cutoff=np.inf)
            closer = inside & (d_to < d_from - _APPROACH_EPS_M)
            if closer.any():
                k = int(np.flatnonzero(closer)[np.argmin(d_to[closer])])
                return (
                    f"the object's move would bring the camera's view to {robot_id}'s {self._names[robot_id][k]} "
                    f"({d_to[k]:.3f} m from {what[k]}, safety distance {self.safety_distance:.3f} m)"
                )
        return None

    def open_jaws_clear(
        self, robot_id: str, q: npt.ArrayLike, *, T_world_object: npt.ArrayLike | None
    ) -> str | None:
        """None when ``robot_id`` at ``q`` (6,) [rad] can open its gripper there: every capsule, the open fingers
        included (also against the camera's line of sight to the object at ``T_world_object``), at least the
        safety distance from the static obstacles; else why not. Opening is no joint command, so the guard
        cannot refuse it on its own: a handover asks before it releases (the other arms are not checked here:
        the two grippers on the cube keep the handover margin, checked on the joint commands)."""
        segments = self._segments(robot_id, np.asarray(q, dtype=np.float64), frozenset())
        T_obj = None if T_world_object is None else np.asarray(T_world_object, dtype=np.float64)
        # only what is inside the safety distance decides (and is named): measured exactly, the rest bounded
        d, what = self._obstacle_distances(robot_id, segments, T_obj, frozenset(), cutoff=self.safety_distance)
        # the base stands on what it is mounted on: it does not move when the gripper opens
        d = np.where([not c.role.moves for c in self._arms[robot_id].capsules], np.inf, d)
        if d.size == 0:
            return None
        k = int(np.argmin(d))
        if d[k] >= self.safety_distance:
            return None
        return (
            f"{robot_id}'s open {self._names[robot_id][k]} would be {d[k]:.3f} m from {what[k]} "
            f"(safety distance {self.safety_distance:.3f} m)"
        )

    def _a_max(self, robot_id: str) -> Array:
        """(6,) the arm's acceleration limits [rad/s²] (inf: none; arm models without ``a_max`` have none)."""
        a = getattr(self._arms[robot_id], "a_max", None)
        return np.full(6, np.inf) if a is None else np.asarray(a, dtype=np.float64)

    def _jaw_width(self, robot_id: str, holder_ids: Set[str]) -> float | None:
        return self.object_size if robot_id in holder_ids and self.object_size is not None else None

    def _segments(self, robot_id: str, q: Array, holder_ids: Set[str]) -> Array:
        """(n_caps, 2, 3) world capsule axes of ``robot_id`` at ``q`` (6,) [rad] (read-only).

        Memoised on the exact joint values (and jaw width): a tick asks for the same configurations again
        and again (an arm's last command, the other arms' commands, one arm's new command that is the next
        tick's last one), and each forward pass costs ~0.1 ms of numpy overhead."""
        jaw = self._jaw_width(robot_id, holder_ids)
        key = (robot_id, jaw, q.tobytes())
        cached = self._segment_cache.get(key)
        if cached is not None:
            return cached
        arm = self._arms[robot_id]
        if jaw is None:
            seg = np.asarray(arm.capsule_segments(q[None]))[0]
        else:
            seg = np.asarray(arm.capsule_segments(q[None], jaw_width=jaw))[0]
        self._remember_segments(key, seg)
        return seg

    def _remember_segments(self, key: tuple[str, float | None, bytes], seg: Array) -> None:
        seg.flags.writeable = False
        if len(self._segment_cache) >= _SEGMENT_CACHE_SIZE:
            del self._segment_cache[next(iter(self._segment_cache))]  # the oldest entry
        self._segment_cache[key] = seg

    def _obstacle_distances(
        self,
        robot_id: str,
        segments: Array,
        T_world_object: Array | None,
        holder_ids: Set[str],
        *,
        cutoff: float = np.inf,
    ) -> tuple[Array, Sequence[str]]:
        """(n_caps,) distances [m] to static obstacles and the line of sight, and what each is to (exact below
        ``cutoff``, only known to be ≥ it above: ``CollisionScene.link_distances``)."""
        d, what = self._obstacle_distances_rows(
            robot_id, segments[None], T_world_object, holder_ids, cutoff=cutoff
        )
        return d[0], what[0]

    def _obstacle_distances_rows(
        self,
        robot_id: str,
        segments: Array,
        T_world_object: Array | None,
        holder_ids: Set[str],
        *,
        cutoff: float = np.inf,
    ) -> tuple[Array, list[Sequence[str]]]:
        """:meth:`_obstacle_distances` of several configurations' capsules (n, n_caps, 2, 3) in one query:
        (n, n_caps) distances [m] and names."""
        arm = self._arms[robot_id]
        n, n_caps = segments.shape[:2]
        if self._scene is None:
            return np.full((n, n_caps), np.inf), [[""] * n_caps for _ in range(n)]
        exclude = self._finger_indices[robot_id] if robot_id in holder_ids else []
        result = self._scene.link_distances(
            segments,
            arm.capsule_radii,
            T_world_object=T_world_object,
            others=[],
            include_line_of_sight=T_world_object is not None,
            exclude_links_from_los=exclude,
            cutoff=cutoff,
        )
        sources = result.sources
        names: list[Sequence[str]] = [_NearestNames(row, sources) for row in np.asarray(result.nearest_index)]
        return np.asarray(result.distance, dtype=np.float64), names

    def _arm_margins(self, robot_id: str, other_id: str, transfer_ids: Set[str]) -> Array:
        """(n_caps, n_caps_other) margin per capsule pair [m] (read-only, built once per case)."""
        key = (robot_id, other_id, robot_id in transfer_ids and other_id in transfer_ids)
        margins = self._margins.get(key)
        if margins is None:
            own = self._gripper_mask[robot_id]
            other = self._gripper_mask[other_id]
            margins = np.full((own.size, other.size), self.safety_distance)
            if key[2]:
                margins[np.ix_(own, other)] = self.handover_safety_distance
            margins.flags.writeable = False
            self._margins[key] = margins
        return margins

    def _sweep_obstacle_distances(
        self,
        robot_id: str,
        sweep: list[Array],
        T_world_object: npt.ArrayLike | None,
        holder_ids: Set[str],
        *,
        cutoff: float,
    ) -> dict[bytes, tuple[Array, Sequence[str]]]:
        """Obstacle distances (exact below ``cutoff``) of every configuration (6,) [rad] of a swept step, by
        its bytes, from one forward pass (the capsules go to the memo of :meth:`_segments`) and one scene
        query."""
        arm = self._arms[robot_id]
        jaw = self._jaw_width(robot_id, holder_ids)
        todo = [k for k, q_k in enumerate(sweep) if (robot_id, jaw, q_k.tobytes()) not in self._segment_cache]
        if todo:
            Q = np.stack([sweep[k] for k in todo])
            S = np.asarray(arm.capsule_segments(Q) if jaw is None else arm.capsule_segments(Q, jaw_width=jaw))
            for row, k in enumerate(todo):
                self._remember_segments((robot_id, jaw, sweep[k].tobytes()), S[row].copy())
        segments = np.stack([self._segments(robot_id, q_k, holder_ids) for q_k in sweep])
        T_obj = None if T_world_object is None else np.asarray(T_world_object, dtype=np.float64)
        d, what = self._obstacle_distances_rows(robot_id, segments, T_obj, holder_ids, cutoff=cutoff)
        return {q_k.tobytes(): (d[k], what[k]) for k, q_k in enumerate(sweep)}

    def _check_collisions(
        self,
        robot_id: str,
        q_last: Array,
        q: Array,
        *,
        q_others: Mapping[str, npt.ArrayLike],
        T_world_object: npt.ArrayLike | None,
        holder_ids: Set[str],
        transfer_ids: Set[str],
        report_distance: bool = True,
        obstacle_memo: Mapping[bytes, tuple[Array, Sequence[str]]] | None = None,
    ) -> GuardVerdict:
        arm = self._arms[robot_id]
        T_obj = None if T_world_object is None else np.asarray(T_world_object, dtype=np.float64)
        seg_new = self._segments(robot_id, q, holder_ids)
        seg_last: Array | None = None
        names = self._names[robot_id]
        min_d = float("inf")
        nearest: str | None = None
        # Without a distance to report only the capsules inside the margin matter: the scene measures exactly
        # what is closer than the safety distance at q, and at q_last closer than safety + 2ε (a capsule
        # inside at q whose q_last distance is beyond that moved closer by more than ε either way).
        cutoff_new = np.inf if report_distance else self.safety_distance
        cutoff_last = np.inf if report_distance else self.safety_distance + 2.0 * _APPROACH_EPS_M

        if obstacle_memo is not None:
            d_obs, what = obstacle_memo[q.tobytes()]
        else:
            d_obs, what = self._obstacle_distances(robot_id, seg_new, T_obj, holder_ids, cutoff=cutoff_new)
        if d_obs.size:
            k = int(np.argmin(d_obs))
            min_d, nearest = float(d_obs[k]), what[k]
        inside = d_obs < self.safety_distance
        if inside.any():
            seg_last = self._segments(robot_id, q_last, holder_ids)
            if obstacle_memo is not None:
                d_obs_last = obstacle_memo[q_last.tobytes()][0]
            else:
                d_obs_last, _ = self._obstacle_distances(robot_id, seg_last, T_obj, holder_ids, cutoff=cutoff_last)
            closer = inside & (d_obs < d_obs_last - _APPROACH_EPS_M)
            if closer.any():
                k = int(np.flatnonzero(closer)[np.argmin(d_obs[closer])])
                return self._refuse(
                    robot_id,
                    q_last,
                    f"into collision: {names[k]} {d_obs[k]:.3f} m from {what[k]} "
                    f"(safety distance {self.safety_distance:.3f} m)",
                    min_distance_m=float(d_obs[k]),
                    nearest=what[k],
                )

        for other_id, q_other_like in q_others.items():
            if other_id == robot_id or other_id not in self._arms:
                continue
            q_other = np.asarray(q_other_like, dtype=np.float64)
            seg_other = self._segments(other_id, q_other, holder_ids)
            radii_other = self._arms[other_id].capsule_radii
            margins = self._arm_margins(robot_id, other_id, transfer_ids)
            pairs: tuple[IntArray, ...] | None = None  # the pairs measured (None: all)
            if not report_distance:
                near = (
                    _pair_box_gaps(seg_new, arm.capsule_radii, seg_other, radii_other) < margins + _BOX_GAP_SLACK_M
                )
                if not near.any():
                    continue  # every pair's bounding boxes are farther apart than its margin: none is inside
                pairs = np.nonzero(near)
            D = _pair_distances(seg_new, arm.capsule_radii, seg_other, radii_other, pairs)
            i, j = np.unravel_index(int(np.argmin(D)), D.shape)
            if D[i, j] < min_d:
                min_d, nearest = float(D[i, j]), f"{other_id}:{self._names[other_id][j]}"
            inside_pairs = margins > D
            if not inside_pairs.any():
                continue
            if seg_last is None:
                seg_last = self._segments(robot_id, q_last, holder_ids)
            D_last = _pair_distances(seg_last, arm.capsule_radii, seg_other, radii_other, np.nonzero(inside_pairs))
            closer = inside_pairs & (D_last - _APPROACH_EPS_M > D)
            if closer.any():
                flat = np.flatnonzero(closer)
                k = int(flat[np.argmin(D.reshape(-1)[flat])])
                i, j = np.unravel_index(k, D.shape)
                return self._refuse(
                    robot_id,
                    q_last,
                    f"into collision: {names[i]} {D[i, j]:.3f} m from "
                    f"{other_id}'s {self._names[other_id][j]} "
                    f"(safety distance {margins[i, j]:.3f} m)",
                    min_distance_m=float(D[i, j]),
                    nearest=f"{other_id}:{self._names[other_id][j]}",
                )
        return GuardVerdict(True, q.copy(), None, min_distance_m=min_d, nearest=nearest)

    def _refuse(
        self,
        robot_id: str,
        q_last: Array,
        reason: str,
        *,
        min_distance_m: float = float("inf"),
        nearest: str | None = None,
        details: Mapping[str, float] | None = None,
    ) -> GuardVerdict:
        return GuardVerdict(
            False,
            q_last.copy(),
            f"{robot_id}: {reason}",
            min_distance_m=min_distance_m,
            nearest=nearest,
            details=dict(details or {}),
        )
