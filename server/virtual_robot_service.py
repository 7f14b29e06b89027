"""The Virtual Robot service: the lifespan object that owns the cell, the core, the backends and the cycles.

Two deadline-driven loops (:class:`~server.runtime.deadline_timer.DeadlineTimer`, absolute next-tick times):

- the command loop every T_c (``method.timing.comm_period_s``, 18 ms): read every backend's feedback and
  status, hold on a fault or a stale feedback stream (within this cycle), integrate the operator's twist,
  tick the cell controller with the operator target, stream each arm's guarded joint command and gripper
  command;
- the selection loop every T_s (``selection_period_s``, 144 ms): sample the operator trajectory, run
  ``evaluator.evaluate`` in a worker PROCESS (:class:`~server.runtime.selection_worker.SelectionWorker`; a
  thread of this process would hold the GIL in many small numpy calls and delay the command loop), pass the
  result to the controller, and publish a ``state`` message to every client. A late or dead worker holds
  the Virtual Robot with the reason and is restarted. ``selection_worker=False`` runs the evaluator in a
  thread instead (``asyncio.to_thread``; tests of the protocol, and the benchmark's comparison).

Holds latch: an operator ``hold``, a REST hold, the operator's disconnection and a backend fault all stop
the target and the arms, and only ``resume`` releases them (refused while the holding arm is faulted).
A new hold also tells every backend to stop where it is (:meth:`ArmBackend.hold`; val3: STOP, seq −4). A
faulted arm is not commanded; a command its backend refuses (``BackendError``) faults it. While an arm is
faulted, and on the cycle its fault clears (reconnected, fresh feedback), the controller continues it from
its measured joints (:meth:`CellController.resync`), never from commands it did not execute.

The service is the wiring; the parts are their own objects: the core (:func:`~server.runtime.core.
build_core`), where a selection cycle runs (:class:`~server.runtime.selection_runner.SelectionRunner`), which
arms are faulted (:class:`~server.runtime.backend_supervisor.BackendSupervisor`, pure), the one hold latch
(:class:`~server.runtime.hold_latch.HoldLatch`), the reach check (:func:`robots.kinematics.object_reach.
object_reachable`), the state views (:mod:`server.runtime.state_views`), the clients' fan-out
(:class:`~server.runtime.state_publisher.StatePublisher`) and the demos (:class:`~server.demo.demo_slot.
DemoSlot`). Its clients see it through :class:`server.service_api.ServiceApi`.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig, Pose
from robots.collision.obstacle import validated_pose
from robots.geometry.se3 import pose_matrix
from robots.kinematics.cube_grasps import grasp_faces
from robots.kinematics.object_reach import object_reachable
from robots.planning.cell_controller import ControllerOutput
from robots.selection.selection_result import (
    EvaluationInput,
    SelectionResult,
)
from server.backends import make_backend
from server.backends.arm_backend import ArmBackend, BackendError, GripperState
from server.backends.joint_limits import HasJointLimits, JointLimits
from server.demo.demo_slot import DemoSlot
from server.recording.service_recording import ServiceRecording
from server.recording.session_recorder import SessionRecorder
from server.runtime.backend_supervisor import BackendReport, BackendSupervisor, FaultEvent
from server.runtime.core import Core, build_core
from server.runtime.deadline_timer import PRECISE_TAIL_S, DeadlineTimer
from server.runtime.following_error import FollowingErrorWatchdog
from server.runtime.hold_latch import HoldLatch
from server.runtime.prometheus_metrics import ServicePrometheus
from server.runtime.selection_runner import SelectionRunner
from server.runtime.selection_worker import SelectionWorker, SelectionWorkerError
from server.runtime.state_publisher import StatePublisher
from server.runtime.state_views import evaluation_input, robot_info, state_message
from server.teleop.messages import (
    ErrorCode,
    HoldCommand,
    OperatorCommand,
    PoseCommand,
    ProtocolError,
    ResumeCommand,
    TwistCommand,
)
from server.teleop.operator_target import OperatorTarget

logger = logging.getLogger(__name__)

FEEDBACK_SILENCE_S = 0.1
"""A backend without feedback this long (and at least 3·T_c) is faulted [s]: five periods of the val3 driver's
50 Hz JOINT_POSITION stream."""

Array = npt.NDArray[np.float64]

SELECTION_TIMEOUT_PERIODS = 4.0
"""An evaluation unanswered after this many selection periods is a worker fault (hold, restart) [T_s]."""
HISTORY_S = 60.0
"""Index history kept per robot [s]."""
HOLD_REASONS = {"console": "hold from the console"}
"""The reason a ``hold`` command latches, by its source (``handle_command``'s); any other: "operator hold"."""


@dataclass
class ServiceMetrics:
    """What the benchmark and /api/health read."""

    latency_s: deque[float] = field(default_factory=lambda: deque(maxlen=4096))
    """Operator command accepted → first joint command sent with it [s]."""
    selection_compute_s: deque[float] = field(default_factory=lambda: deque(maxlen=1024))
    """evaluator.evaluate durations [s]."""
    commands_sent: int = 0


class VirtualRobotService:
    """See the module docstring. Built by :func:`server.app.create_app`, started by its lifespan."""

    def __init__(
        self,
        cell: CellConfig,
        *,
        token: str,
        core: Core | None = None,
        load: bool = True,
        selection_worker: bool = True,
        clock: Callable[[], float] = time.monotonic,
        recorder: SessionRecorder | None = None,
    ) -> None:
        self.cell = cell
        self.clock = clock
        """The service's monotonic clock [s]: every tick, timestamp and timeout reads it (simulated time in
        :class:`~server.simulation.simulated_session.SimulatedSession`); the backends it builds share it."""
        self.recording = ServiceRecording(recorder)
        """The session's MCAP recording (:mod:`server.recording`; off when ``recorder`` is None)."""
        self.token = token
        timing = cell.method.timing
        self.comm_period_s = timing.comm_period_s
        self.selection_period_s = timing.selection_period_s
        self.core_error: str | None = None
        if core is None and load:
            core = build_core(cell, selection=not selection_worker)
        elif core is None:
            self.core_error = "algorithm core not loaded"
        self.core = core
        self.worker: SelectionWorker | None = None
        """The selection's worker process (None: the selection runs in a thread, or there is no core)."""
        if core is not None and core.selection is None:
            self.worker = SelectionWorker(cell, timeout_s=SELECTION_TIMEOUT_PERIODS * self.selection_period_s)
        self._stop_task: asyncio.Task[None] | None = None
        self.limits: dict[str, HasJointLimits] = {
            r.id: (core.arms[r.id] if core is not None else JointLimits.from_robot(r)) for r in cell.robots
        }
        holder = cell.object.initial_holder or cell.robots[0].id
        # simulated arms start where the controller expects them: the holder at the IK of the object's initial
        # pose (its gripper closed on it), the others at home_q
        q_start = core.controller.initial_q if core is not None else {}
        self.backends: dict[str, ArmBackend] = {
            r.id: make_backend(
                r,
                self.limits[r.id],
                cell.gripper,
                self.comm_period_s,
                gripper_closed=(r.id == holder),
                q_initial=q_start.get(r.id),
                clock=clock,
            )
            for r in cell.robots
        }
        o = cell.object.initial_pose
        self.T_world_object: Array = pose_matrix(o.position, o.orientation)
        self.hold_latch = HoldLatch()
        """The one hold latch (see the module docstring); the operator target refuses motion from it too."""
        self.target = OperatorTarget(
            cell.server,
            timing,
            T_world_target=self.T_world_object,
            reachable=self.reachable,
            hold_latch=self.hold_latch,
        )
        self._faces = grasp_faces(cell.object)
        """The cube face of each grasp (a held face is busy at every jaw angle)."""
        self.obstacle_poses: dict[str, Pose] = {ob.name: ob.pose for ob in cell.obstacles}
        self.selection_runner = (
            SelectionRunner(cell, core, worker=self.worker, obstacle_poses=self.obstacle_poses)
            if core is not None
            else None
        )
        """Where each selection cycle runs (:class:`~server.runtime.selection_runner.SelectionRunner`)."""
        self.following = FollowingErrorWatchdog([r.id for r in cell.robots], comm_period_s=self.comm_period_s)
        """Measured vs commanded joints of every arm: a following error faults the arm until a resume."""
        self.demos = DemoSlot(self)
        """The built-in demos, at most one playing as the operator."""
        self.last_output: ControllerOutput | None = None
        self.last_result: SelectionResult | None = None
        self.last_state: dict[str, Any] | None = None
        self.cycle = 0
        self.history: dict[str, deque[dict[str, float | None]]] = {
            r.id: deque(maxlen=int(HISTORY_S / self.selection_period_s) + 1) for r in cell.robots
        }
        window = cell.method.prediction.window_max
        self._trajectory: deque[tuple[float, Array, Array]] = deque(maxlen=window)
        self.command_timer = DeadlineTimer(self.comm_period_s, precise_tail_s=PRECISE_TAIL_S)
        self.selection_timer = DeadlineTimer(self.selection_period_s)
        self.metrics = ServiceMetrics()
        self.prometheus = ServicePrometheus(self._scrape_values)
        """``GET /metrics``: the same figures as histograms and counters."""
        self.publisher = StatePublisher()
        """The state messages' fan-out to the WebSocket clients."""
        self.operator: object | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._command_tick_done = asyncio.Event()
        """Set (and replaced) after every command tick: the selection loop applies its result then."""
        self.started_at_s = self.clock()
        self.supervisor = BackendSupervisor(
            stale_s=max(3.0 * self.comm_period_s, FEEDBACK_SILENCE_S), started_at_s=self.started_at_s
        )
        """Which arms are faulted and why (:meth:`_check_backends` feeds it every command tick)."""
        self.faults = self.supervisor.faults
        """The arms faulted now, with the reason (never selected nor commanded)."""
        self.fault_log = self.supervisor.fault_log
        """Every fault and its clearing, latest last (``/api/robots/{id}``)."""
        if self.core_error is not None:
            self._latch_hold(self.core_error)

    # ------------------------------------------------------------------ lifecycle

    async def start(self) -> None:
        self.recording.start(self)
        if self.worker is not None:
            try:
                await asyncio.to_thread(self.worker.start)
            except SelectionWorkerError as e:
                self._latch_hold(e.reason)
        for backend in self.backends.values():
            await backend.start()
        self._tasks = [
            asyncio.create_task(self._command_loop(), name="command-loop"),
            asyncio.create_task(self._selection_loop(), name="selection-loop"),
        ]

    async def stop(self) -> None:
        """Hold (each backend stops where its arm is: val3 STOP), end the loops and the worker, stop backends."""
        if self._tasks:
            self._latch_hold("service shutting down")
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._tasks = []
        if self.selection_runner is not None:
            await self.selection_runner.stop()
        if self._stop_task is not None:
            with contextlib.suppress(Exception):
                await self._stop_task
        for backend in self.backends.values():
            await backend.stop()
        await asyncio.to_thread(self.recording.stop)

    # ------------------------------------------------------------------ operator

    # ------------------------------------------------------------------ demos (CLI --demo, console controls)

    @property
    def demo_names(self) -> tuple[str, ...]:
        """The built-in demos this cell can play."""
        return self.demos.names

    @property
    def demo_playing(self) -> bool:
        return self.demos.playing

    def start_demo(self, name: str) -> None:
        """Play a built-in trajectory as the operator (refused while an operator or another demo is on)."""
        self.demos.start(name)

    def stop_demo(self) -> None:
        """Stop the demo: it gives the operator slot back and the Virtual Robot holds (an operator left)."""
        self.demos.stop()

    def claim_operator(self, client: object) -> bool:
        """Make ``client`` the operator if nobody is; one operator at a time."""
        if self.operator is not None:
            return False
        self.operator = client
        self.recording.operator_session("claimed")
        return True

    def release_operator(self, client: object, *, reason: str = "operator disconnected") -> None:
        """The operator left: hold (within this comm cycle) until a new operator resumes."""
        if self.operator is client:
            self.operator = None
            self.recording.operator_session("released", reason)
            self._latch_hold(reason)

    def handle_command(self, msg: OperatorCommand, *, raw: str | None = None, source: str = "demo") -> None:
        """Apply one validated operator command; raise :class:`ProtocolError` (nothing changes) if refused.

        ``raw``: the text it was parsed from (recorded as received; default: the command's JSON)."""
        try:
            self._apply_command(msg, source)
        except ProtocolError as e:
            self.recording.operator_input(source, raw or msg.model_dump_json(), str(e.code))
            raise
        self.recording.operator_input(source, raw or msg.model_dump_json(), None)

    def _apply_command(self, msg: OperatorCommand, source: str) -> None:
        now = self.clock()
        if isinstance(msg, PoseCommand):
            self._refuse_if_held()
            self.target.set_pose(msg.position, msg.orientation, now_s=now)
        elif isinstance(msg, TwistCommand):
            self._refuse_if_held()
            self.target.set_twist(msg.linear, msg.angular, now_s=now)
        elif isinstance(msg, HoldCommand):
            self._latch_hold(HOLD_REASONS.get(source, "operator hold"))
        elif isinstance(msg, ResumeCommand):
            self._resume()

    def hold(self, reason: str) -> None:
        """Hold the Virtual Robot: the target freezes and the controller stops the arms (REST, console)."""
        self.recording.operator_input("api", '{"type":"hold"}', None)
        self._latch_hold(reason)

    def resume(self) -> None:
        """Release a hold; raise :class:`ProtocolError` (cannot_resume) while it is unsafe (REST, demo)."""
        try:
            self._resume()
        except ProtocolError as e:
            self.recording.operator_input("api", '{"type":"resume"}', str(e.code))
            raise
        self.recording.operator_input("api", '{"type":"resume"}', None)

    def _resume(self) -> None:
        if self.core is None:
            raise ProtocolError(ErrorCode.CANNOT_RESUME, self.core_error or "algorithm core not loaded")
        if self.worker is not None and not self.worker.alive:
            raise ProtocolError(ErrorCode.CANNOT_RESUME, "the selection worker is not running (restarting)")
        holders = self.holders()
        # a following error is cleared by this resume (below): only the backends' own faults refuse it
        faults = {r: f for r, f in self.faults.items() if f != self.following.fault(r)}
        faulted_holders = [r for r in holders if r in faults]
        if faulted_holders or (not holders and faults):
            raise ProtocolError(
                ErrorCode.CANNOT_RESUME,
                "faulted: " + ", ".join(f"{r}: {faults[r]}" for r in (faulted_holders or faults)),
            )
        self.hold_latch.release()
        for rid in self.following.clear_faults():  # the operator saw the reason; a still blocked arm trips again
            if rid in self.faults:
                self.supervisor.clear(rid, self.clock())
            fb = self.backends[rid].feedback()
            if fb is not None:
                # the arm stopped short of its commands: continue from where it is, and so does the target (the
                # object pose of the commanded joints would be a jump the arm cannot follow)
                self.core.controller.resync(rid, fb.q)
                self.T_world_object = np.asarray(self.core.controller.T_world_object, dtype=np.float64)
        self.target.resume(self.T_world_object, now_s=self.clock())
        self.core.controller.resume()
        logger.info("resumed")

    @property
    def held(self) -> bool:
        return self.hold_latch.held

    @property
    def hold_reason(self) -> str | None:
        return self.hold_latch.reason

    def _latch_hold(self, reason: str) -> None:
        if self.hold_latch.latch(reason):
            logger.warning("hold: %s", reason)
            self.prometheus.hold(reason)
            self._stop_arms()
        self.target.hold(reason)
        if self.core is not None:
            self.core.controller.hold(reason)

    def _stop_arms(self) -> None:
        """On a new hold: every backend stops where its arm is (val3: STOP, seq −4, drops buffered points)."""
        try:
            asyncio.get_running_loop()
        except RuntimeError:  # not started yet: nothing moves
            return
        if self._stop_task is not None and not self._stop_task.done():
            return

        async def stop_all() -> None:
            for rid, backend in self.backends.items():
                try:
                    await backend.hold()
                except Exception:  # one arm's link must not keep the others moving
                    logger.exception("%s: hold failed", rid)

        self._stop_task = asyncio.create_task(stop_all(), name="hold-backends")

    def _refuse_if_held(self) -> None:
        if self.hold_latch.held:
            raise ProtocolError(ErrorCode.HELD, f"held ({self.hold_latch.reason}); send resume first")

    # ------------------------------------------------------------------ reach check (IK of every arm)

    def reachable(self, T_world_object: Array) -> bool:
        """Some non-faulted arm reaches ``T_world_object`` (4, 4) with a free grasp
        (:func:`~robots.kinematics.object_reach.object_reachable`, from the arms' measured joints).

        The operator target calls it on every pose message and every twist step (``pose_matrix`` of a unit
        quaternion: rigid); any other pose is checked there once, like the IK would."""
        if self.core is None:
            return False
        return object_reachable(
            T_world_object,
            self.core.arms,
            self.core.T_tool_object,
            self._faces,
            q_ref={rid: self._measured_q(rid) for rid in self.core.arms},
            holders=self.holders(),
            committed=self.committed_grasps(),
            faulted=self.faults,
        )

    def _measured_q(self, rid: str) -> Array:
        """(6,) the arm's measured joints, or its home before any feedback [rad]."""
        fb = self.backends[rid].feedback()
        return fb.q if fb is not None else np.asarray(self.cell.robot(rid).home_q)

    def holders(self) -> dict[str, int | None]:
        """robot id → grasp, for the arms holding the object (the controller's word)."""
        out = self.last_output
        grasps = self.core.controller.committed_grasps if self.core is not None else {}
        if out is None:
            holder = self.cell.object.initial_holder or self.cell.robots[0].id
            return {holder: grasps.get(holder, self.cell.object.initial_grasp)}
        return {rid: grasps.get(rid) for rid in sorted(out.holders)}

    def committed_grasps(self) -> dict[str, int]:
        """robot id → grasp of every arm on the object or approaching/leaving it (busy for the others)."""
        return self.core.controller.committed_grasps if self.core is not None else {}

    # ------------------------------------------------------------------ obstacles

    def move_obstacle(self, name: str, pose: Pose) -> None:
        """Move a named obstacle; applied to the collision scene between two selection cycles.

        Raises KeyError (no such obstacle) or InvalidPoseError (not a rigid finite pose); nothing changes then."""
        if name not in self.obstacle_poses:
            raise KeyError(name)
        # raises InvalidPoseError before anything changes: a pose the scene would refuse at the next cycle
        T = validated_pose(pose_matrix(pose.position, pose.orientation), what=f"pose of obstacle {name!r}")
        self.obstacle_poses[name] = pose
        if self.selection_runner is not None:
            self.selection_runner.move_obstacle(name, T)

    # ------------------------------------------------------------------ publishing

    def subscribe(self) -> asyncio.Queue[str]:
        """A queue of every ``state`` message from now on (JSON text)."""
        return self.publisher.subscribe()

    def unsubscribe(self, q: asyncio.Queue[str]) -> None:
        self.publisher.unsubscribe(q)

    @property
    def client_count(self) -> int:
        return self.publisher.client_count

    # ------------------------------------------------------------------ command loop (T_c)

    def _check_backends(self, now: float, *, readers_had_turn: bool = True) -> set[str]:
        """Mark faulted arms (and hold); return the arms whose fault cleared in this cycle.

        The decision is :meth:`BackendSupervisor.step`'s, from each backend's status and feedback age;
        ``readers_had_turn``: the loop's other tasks (the backends' readers) ran since the previous check
        (False for a tick the command timer runs straight after an overrun one, without sleeping).
        """
        reports = {}
        for rid, backend in self.backends.items():
            st = backend.status()
            fb = backend.feedback()
            reports[rid] = BackendReport(
                connected=st.connected,
                faulted=st.faulted,
                reason=st.reason,
                feedback_time_s=None if fb is None else fb.time_s,
                supervises_feedback=backend.supervises_feedback,
                following_error=self.following.fault(rid),
            )
        step = self.supervisor.step(now, reports, readers_had_turn=readers_had_turn)
        for e in step.faulted:
            self.prometheus.fault(e.robot_id)
            self._latch_hold(f"{e.robot_id} {e.reason}")
        for e in step.changed:
            logger.warning("%s: %s", e.robot_id, e.reason)
        for e in step.cleared:
            logger.info("%s: fault cleared (%s)", e.robot_id, e.reason)
        return {e.robot_id for e in step.cleared}

    def _mark_faulted(self, rid: str, reason: str) -> None:
        """The arm is never selected nor commanded until its backend reports it sound again; hold."""
        if self.supervisor.fault(rid, reason, self.clock()):
            self.prometheus.fault(rid)
        self._latch_hold(f"{rid} {reason}")

    async def _command_loop(self) -> None:
        while True:
            await self.command_timer.wait()
            self.prometheus.command_jitter_s.observe(self.command_timer.lateness_s[-1])
            try:
                await self._command_tick(readers_had_turn=self.command_timer.slept)
            except Exception:  # a bug must not silently stop the arms' stream: hold and log
                logger.exception("command tick failed")
                self._latch_hold("internal error in the command loop")
            # the selection loop applies its result now, in this period's slack, not at the next deadline
            self._command_tick_done.set()
            self._command_tick_done = asyncio.Event()

    async def _command_tick(self, *, readers_had_turn: bool = True) -> None:
        now = self.clock()
        cleared = self._check_backends(now, readers_had_turn=readers_had_turn)
        self.target.step(now, T_world_object=self.T_world_object)
        unsent_since = self.target.take_unsent_since()  # the operator commands this tick's target carries
        if self.core is None:
            return
        measured = {}
        for rid, b in self.backends.items():
            fb = b.feedback()
            measured[rid] = fb.q if fb is not None else np.asarray(self.cell.robot(rid).home_q)
            if fb is not None and (rid in self.faults or rid in cleared):
                # its commands are not delivered: the controller continues from where the arm really is (on
                # reconnection: from the fresh feedback), never from a command it did not execute
                self.core.controller.resync(rid, fb.q)
                self.following.reset(rid)
            elif fb is not None and not self.held:
                error = self.following.check(rid, fb.time_s, fb.q, now_s=now)
                if error is not None:
                    self._mark_faulted(rid, error)
        if self.held:
            self.following.reset_all()  # STOP leaves the arms short of their last points: nothing to follow
            # a latched hold (operator, lost link, fault, worker) freezes every arm: no new gripper command, no
            # transfer or idle move progresses; the backends stop (val3: STOP was sent when the hold latched).
            # Arms still moving brake at their acceleration limits: the controller (held) steps their stop, the
            # one the guard checked, and a backend whose STOP is that same stop (the sim) is sent it, so it comes
            # to rest on the controller's last command. The controller resumes from its commands after `resume`.
            if self.core.controller.moving:
                out = self.core.controller.brake({rid: b.gripper.state for rid, b in self.backends.items()})
                self.last_output = out
                self.T_world_object = np.asarray(out.T_world_object, dtype=np.float64)
                for rid, q in out.commands.items():
                    backend = self.backends[rid]
                    if rid not in self.faults and backend.brakes_with_the_controller:
                        try:
                            await backend.send_joint_command(q)
                        except BackendError as e:
                            self._mark_faulted(rid, f"command refused: {e}")
            self.recording.command_tick(self, now, None)
            return
        grippers = {rid: b.gripper.state for rid, b in self.backends.items()}
        out = self.core.controller.tick(now, measured, grippers, self.target.T_world_target)
        self.last_output = out
        self.prometheus.active_arm(out.active_id)
        self.T_world_object = np.asarray(out.T_world_object, dtype=np.float64)
        for rid, q in out.commands.items():
            if rid in self.faults:
                continue
            try:
                await self.backends[rid].send_joint_command(q)
            except BackendError as e:  # refused, nothing sent (not ready, out of limits): fault and hold
                self._mark_faulted(rid, f"command refused: {e}")
                continue
            self.following.command_sent(rid, self.clock(), q, measured[rid])
            self.metrics.commands_sent += 1
        for rid, closed in out.gripper.items():
            if rid not in self.faults:
                await self.backends[rid].gripper.set_closed(bool(closed))
        if unsent_since is not None and out.commands:
            # message in → joint command out, from the oldest operator command this tick carries
            self.metrics.latency_s.append(self.clock() - unsent_since)
            self.prometheus.command_latency_s.observe(self.metrics.latency_s[-1])
        self.recording.command_tick(self, now, out)

    # ------------------------------------------------------------------ selection loop (T_s)

    async def _selection_loop(self) -> None:
        if self._command_loop_running():
            # phase: the first selection deadline right after a command tick, and with T_s = 8·T_c every later
            # one too (both timers keep absolute deadlines), so a cycle's own work (its input, the request to the
            # worker) runs in a command period's slack, never in the tail before a tick, delaying its start
            await self._command_tick_done.wait()
        while True:
            due = await self.selection_timer.wait()
            try:
                await self._selection_tick(due)
            except Exception:
                logger.exception("selection tick failed")
                self._latch_hold("internal error in the selection loop")

    def _command_loop_running(self) -> bool:
        return bool(self._tasks) and not self._tasks[0].done()

    async def _selection_tick(self, now: float) -> None:
        self.cycle += 1
        self._trajectory.append((now, self.target.position, self.target.orientation_wxyz))
        result: SelectionResult | None = None
        if self.core is not None:
            # the active arm the evaluation's input is built with (see _evaluation_input)
            active_at_request = self.last_output.active_id if self.last_output is not None else None
            result = await self._evaluate(now)
            if result is not None and self._command_loop_running():
                # the result came at an arbitrary moment: apply it right after the next command tick, so
                # that this work (idle postures, ~2-4 ms) never delays a command tick's wake-up
                await self._command_tick_done.wait()
            if result is not None:
                self.apply_selection(result, time_s=now, computed_for_active=active_at_request)
                for rid, ev in result.robots.items():
                    if rid in self.history:
                        self.history[rid].append(
                            {"time": now, "RJ": ev.RJ, "Phi": ev.Phi, "CR": ev.CR, "Reval": ev.Reval, "Q": ev.Q}
                        )
        self.last_state = self.state_message(now)
        self.publisher.publish(self.last_state)
        self.recording.selection_tick(self.cycle, now, result, self.last_state)

    def apply_selection(self, result: SelectionResult, *, time_s: float, computed_for_active: str | None) -> None:
        """Hand a selection result to the controller (a handover may start) and the operator target (its speed
        scale); ``computed_for_active``: the active arm the evaluation's input was built with."""
        assert self.core is not None
        self.core.controller.on_selection(result, time_s=time_s, computed_for_active=computed_for_active)
        self.last_result = result
        self.target.speed_scale = result.operator_speed_scale

    async def _evaluate(self, now: float) -> SelectionResult | None:
        """One evaluation (worker process, or a thread); None when the worker failed (then held, restarting)."""
        runner = self.selection_runner
        assert runner is not None
        if not runner.alive:  # died between cycles, or restarting
            self._latch_hold("selection worker not running")
            runner.restart_worker()
            return None
        runner.apply_obstacle_moves()
        inp = self._evaluation_input(now)
        t0 = self.clock()
        try:
            result = await runner.evaluate(inp)
        except SelectionWorkerError as e:
            self._latch_hold(e.reason)
            runner.restart_worker()
            return None
        self.metrics.selection_compute_s.append(self.clock() - t0)
        self.prometheus.selection_compute_s.observe(self.metrics.selection_compute_s[-1])
        return result

    def _evaluation_input(self, now: float) -> EvaluationInput:
        """This cycle's input to the evaluation (:func:`.state_views.evaluation_input`)."""
        return evaluation_input(self, now, self._trajectory)

    # ------------------------------------------------------------------ state

    @property
    def operator_speed_scale(self) -> float:
        """How fast the target may move, as a fraction of the operator's speed, in (0, 1] (1.0: not slowed):
        the selection sets :attr:`OperatorTarget.speed_scale`."""
        scale = float(self.target.speed_scale)
        return min(1.0, scale) if np.isfinite(scale) and scale > 0.0 else 1.0

    def _scrape_values(self) -> dict[str, float]:
        """The counts /metrics reads when it is scraped."""
        return {
            "command_missed": self.command_timer.missed,
            "selection_missed": self.selection_timer.missed,
            "commands": self.metrics.commands_sent,
            "clients": self.client_count,
            "operator": float(self.operator is not None),
            "held": float(self.held),
        }

    def state_message(self, now: float | None = None) -> dict[str, Any]:
        """The ``state`` message of docs/teleop-protocol.md (:func:`.state_views.state_message`)."""
        return state_message(self, self.clock() if now is None else now)

    def robot_info(self, rid: str) -> dict[str, Any]:
        """Joints, limits and backend status of one robot, for REST (:func:`.state_views.robot_info`)."""
        return robot_info(self, rid)


__all__ = ["FaultEvent", "GripperState", "ServiceMetrics", "VirtualRobotService"]
