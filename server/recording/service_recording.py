"""``ServiceRecording``: what the service's hooks hand the recorder, as the messages of
:mod:`server.recording.channels`.

The service calls it at a few points (start/stop, each command tick, each selection tick, each operator
input, the operator slot); the changes (transfer phase, hold, faults, gripper commands) are found here by
comparing with the previous tick, so the service needs no hook per event. Every call builds small dicts of
plain floats and queues them (:meth:`SessionRecorder.record` never waits); with recording off it returns at
once.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from robots.geometry.se3_compiled import matrix_quaternion
from robots.planning.handover import TransferState
from server.recording import channels
from server.recording.session_recorder import SessionRecorder, finite_or_none

if TYPE_CHECKING:
    from robots.planning.cell_controller import ControllerOutput
    from robots.selection.selection_result import SelectionResult
    from server.virtual_robot_service import VirtualRobotService

Array = npt.NDArray[np.float64]


def _floats(x: npt.ArrayLike) -> list[float]:
    values: list[float] = np.asarray(x, dtype=np.float64).ravel().tolist()
    return values


def pose_in_frame(T: npt.ArrayLike, log_time_ns: int) -> dict[str, Any]:
    """A (4, 4) world pose as Foxglove's ``PoseInFrame`` (quaternion x, y, z, w)."""
    M = np.asarray(T, dtype=np.float64)
    return position_quat_in_frame(M[:3, 3], matrix_quaternion(M[:3, :3]), log_time_ns)


def position_quat_in_frame(p: Array, q: Array, log_time_ns: int) -> dict[str, Any]:
    """A world position [m] and wxyz quaternion as Foxglove's ``PoseInFrame`` (quaternion x, y, z, w)."""
    return {
        "timestamp": {"sec": log_time_ns // 1_000_000_000, "nsec": log_time_ns % 1_000_000_000},
        "frame_id": "world",
        "pose": {
            "position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
            "orientation": {"x": float(q[1]), "y": float(q[2]), "z": float(q[3]), "w": float(q[0])},
        },
    }


def selection_message(cycle: int, result: SelectionResult) -> dict[str, Any]:
    """``selection/result``: Eqs. (1)–(13) of one cycle, per arm (its best grasp)."""
    return {
        "cycle": cycle,
        "selected": result.selected,
        "hold_reason": result.hold_reason,
        "A": float(result.A),
        "compute_time_s": float(result.compute_time_s),
        "robots": {
            rid: {
                "grasp": ev.grasp,
                "RJ": finite_or_none(ev.RJ),
                "Phi": finite_or_none(ev.Phi),
                "CR": finite_or_none(ev.CR),
                "t_imp_s": finite_or_none(ev.t_imp_s),
                "t_transf_s": finite_or_none(ev.t_transf_s),
                "Av": finite_or_none(ev.availability),
                "Reval": finite_or_none(ev.Reval),
                "dReval_dt": finite_or_none(ev.dReval_dt),
                "Q": finite_or_none(ev.Q),
                "available": bool(ev.available),
                "reason": ev.reason,
                "min_distance_m": finite_or_none(ev.min_distance_m),
                "nearest_obstacle": ev.nearest_obstacle,
            }
            for rid, ev in result.robots.items()
        },
    }


class ServiceRecording:
    """The service's side of a :class:`SessionRecorder` (see module)."""

    def __init__(self, recorder: SessionRecorder | None) -> None:
        self.recorder = recorder if recorder is not None else SessionRecorder.disabled()
        self._phase: tuple[str, str | None, str | None, str | None] | None = None
        """The transfer's phase, from and to arms, and the active arm last recorded."""
        self._hold: tuple[bool, bool, str | None] | None = None
        """Held (latched or by the core), latched, the reason, last recorded."""
        self._faults: dict[str, str] = {}
        self._gripper: dict[str, bool] = {}

    @property
    def on(self) -> bool:
        return self.recorder.active

    def start(self, service: VirtualRobotService, *, cell_source: str | None = None) -> None:
        """Open the file with the session's ``event/session`` message: the cell and every parameter."""
        cell = service.cell.model_dump(mode="json")
        cell["server"].pop("token", None)  # a recording is a file that travels: never the operator's token
        self.recorder.start(
            {
                "cell": cell,
                "cell_source": cell_source,
                "selection_in_worker": service.worker is not None,
            }
        )

    def stop(self) -> None:
        self.recorder.stop()

    def operator_input(self, source: str, text: str, error_code: str | None) -> None:
        """One operator message as received (``source``: websocket, demo, api) and its outcome."""
        if self.on:
            self.recorder.record(
                channels.OPERATOR_INPUT,
                {"source": source, "text": text, "accepted": error_code is None, "error_code": error_code},
            )

    def operator_session(self, event: str, reason: str | None = None) -> None:
        """``claimed`` or ``released`` the operator slot."""
        if self.on:
            self.recorder.record(channels.OPERATOR_SESSION, {"event": event, "reason": reason})

    def command_tick(self, service: VirtualRobotService, now_s: float, output: ControllerOutput | None) -> None:
        """One command tick: measured joints, the commands sent (``output`` None when nothing was sent),
        target and object poses, and the events that changed since the previous tick."""
        if not self.on:
            return
        rec = self.recorder
        for rid, backend in service.backends.items():
            fb = backend.feedback()
            if fb is not None:
                rec.record(channels.joint_measured(rid), {"q": _floats(fb.q)}, now_s)
        if output is not None:
            for rid, q in output.commands.items():
                if rid not in service.faults:
                    rec.record(channels.joint_command(rid), {"q": _floats(q)}, now_s)
            for rid, closed in output.gripper.items():
                if rid not in service.faults and self._gripper.get(rid) != bool(closed):
                    self._gripper[rid] = bool(closed)
                    rec.record(channels.gripper_command(rid), {"closed": bool(closed)}, now_s)
        t_ns = rec.log_time_ns(now_s)
        target = service.target
        rec.record(
            channels.OPERATOR_TARGET, position_quat_in_frame(target.position, target.orientation_wxyz, t_ns), now_s
        )
        rec.record(channels.OPERATOR_OBJECT, pose_in_frame(service.T_world_object, t_ns), now_s)
        self._events(service, now_s)

    def _events(self, service: VirtualRobotService, now_s: float) -> None:
        rec = self.recorder
        out = service.last_output
        transfer = out.transfer if out is not None else TransferState()
        phase = (str(transfer.phase), transfer.from_id, transfer.to_id, out.active_id if out is not None else None)
        if phase != self._phase:
            self._phase = phase
            rec.record(
                channels.EVENT_TRANSFER,
                {"cycle": service.cycle, "phase": phase[0], "from": phase[1], "to": phase[2], "active": phase[3]},
                now_s,
            )
        latched = service.held
        core_held = out is not None and out.held
        reason = service.hold_reason or (out.hold_reason if out is not None and core_held else None)
        hold = (latched or core_held, latched, reason)
        if hold != self._hold:
            self._hold = hold
            rec.record(channels.EVENT_HOLD, {"held": hold[0], "latched": latched, "reason": reason}, now_s)
        if service.faults != self._faults:
            for rid, why in service.faults.items():
                if self._faults.get(rid) != why:
                    rec.record(channels.EVENT_FAULT, {"robot_id": rid, "reason": why, "cleared": False}, now_s)
            for rid, why in self._faults.items():
                if rid not in service.faults:
                    rec.record(channels.EVENT_FAULT, {"robot_id": rid, "reason": why, "cleared": True}, now_s)
            self._faults = dict(service.faults)

    def selection_tick(
        self, cycle: int, now_s: float, result: SelectionResult | None, state: dict[str, Any] | None
    ) -> None:
        """One selection cycle: its result (None when none came) and the state published."""
        if not self.on:
            return
        if result is not None:
            self.recorder.record(channels.SELECTION_RESULT, selection_message(cycle, result), now_s)
        if state is not None:
            self.recorder.record(channels.SELECTION_STATE, {"state": state}, now_s)


__all__ = ["ServiceRecording", "pose_in_frame", "selection_message"]
