"""The service's state as its clients and the core see it: the ``state`` message and a robot's REST view
(JSON dicts), and the evaluation's input.

Read-only views of :class:`~server.virtual_robot_service.VirtualRobotService`: nothing here changes it.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from robots.geometry.se3 import pose_to_position_quat
from robots.planning.handover import TransferState
from robots.selection.selection_result import EvaluationInput, OperatorTrajectory, RobotInput

if TYPE_CHECKING:
    from server.virtual_robot_service import VirtualRobotService

Array = npt.NDArray[np.float64]


def _pose_dict(T: Array) -> dict[str, list[float]]:
    p, q = pose_to_position_quat(T)
    return {"position": [float(x) for x in p], "orientation": [float(x) for x in q]}


def _finite_or_none(x: float | None) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def state_message(svc: VirtualRobotService, now: float) -> dict[str, Any]:
    """The ``state`` message of docs/teleop-protocol.md at ``now`` (the service's clock [s])."""
    out = svc.last_output
    result = svc.last_result
    holders = svc.holders()
    held = svc.held or (out is not None and out.held)
    reason = svc.hold_reason or (out.hold_reason if out is not None else None)
    transfer = out.transfer if out is not None else TransferState()
    robots = []
    for rid, b in svc.backends.items():
        fb = b.feedback()
        ev = result.robots.get(rid) if result is not None else None
        robots.append(
            {
                "id": rid,
                "q": [float(x) for x in (fb.q if fb is not None else svc.cell.robot(rid).home_q)],
                "grasp": holders.get(rid, ev.grasp if ev is not None else None),
                "holding": rid in holders,
                "gripper": str(b.gripper.state),
                "available": rid not in svc.faults and (ev.available if ev is not None else False),
                "fault": svc.faults.get(rid),
                "RJ": _finite_or_none(ev.RJ) if ev else None,
                "Phi": _finite_or_none(ev.Phi) if ev else None,
                "CR": _finite_or_none(ev.CR) if ev else None,
                "Reval": _finite_or_none(ev.Reval) if ev else None,
                "Q": _finite_or_none(ev.Q) if ev else None,
                "reason": ev.reason if ev else None,
            }
        )
    return {
        "type": "state",
        "cycle": svc.cycle,
        "time": now - svc.started_at_s,
        "active": out.active_id if out is not None else next(iter(holders), None),
        "transfer": {"phase": str(transfer.phase), "from": transfer.from_id, "to": transfer.to_id},
        "held": held,
        "reason": reason,
        "operator_speed_scale": svc.operator_speed_scale,
        "object": _pose_dict(svc.T_world_object),
        "target": _pose_dict(svc.target.T_world_target),
        "robots": robots,
    }


def robot_info(svc: VirtualRobotService, rid: str) -> dict[str, Any]:
    """Joints, limits and backend status of one robot (REST)."""
    b = svc.backends[rid]
    lim = svc.limits[rid]
    st = b.status()
    fb = b.feedback()
    return {
        "id": rid,
        "q": None if fb is None else [float(x) for x in fb.q],
        "q_lower": [float(x) for x in lim.q_lower],
        "q_upper": [float(x) for x in lim.q_upper],
        "v_max": [float(x) for x in lim.v_max],
        "gripper": str(b.gripper.state),
        "backend": {
            "kind": svc.cell.robot(rid).backend.kind,
            "connected": st.connected,
            "faulted": st.faulted,
            "reason": st.reason,
            "feedback_age_s": None if fb is None else svc.clock() - fb.time_s,
            "in_motion": st.in_motion,
        },
        "fault": svc.faults.get(rid),
        "fault_log": [
            {"age_s": svc.clock() - e.time_s, "reason": e.reason, "cleared": e.cleared}
            for e in svc.supervisor.log_of(rid)
        ],
    }


def evaluation_input(
    svc: VirtualRobotService, now: float, trajectory: Iterable[tuple[float, Array, Array]]
) -> EvaluationInput:
    """The evaluation's input at ``now`` [s]: each arm's measured joints (home before any feedback), who holds
    or is committed to which grasp, the faults, and ``trajectory``, the operator's sampled target (time [s],
    position (3,) [m], orientation (4,) wxyz), oldest first."""
    holders = svc.holders()
    committed = svc.committed_grasps()
    robots = []
    for rid, b in svc.backends.items():
        fb = b.feedback()
        robots.append(
            RobotInput(
                robot_id=rid,
                q=fb.q if fb is not None else np.asarray(svc.cell.robot(rid).home_q, dtype=np.float64),
                holding=rid in holders,
                grasp=committed.get(rid),
                faulted=rid in svc.faults,
                fault_reason=svc.faults.get(rid),
            )
        )
    times, positions, quats = zip(*trajectory, strict=True)
    active = svc.last_output.active_id if svc.last_output is not None else None
    return EvaluationInput(
        time_s=now,
        robots=tuple(robots),
        trajectory=OperatorTrajectory(
            times_s=np.asarray(times),
            positions=np.asarray(positions),
            orientations_wxyz=np.asarray(quats),
        ),
        active_id=active if active is not None else next(iter(holders), None),
        T_world_object=svc.T_world_object,
        busy_grasps=frozenset(committed.values()),
        object_held=svc.held or (svc.last_output is not None and svc.last_output.held),
    )
