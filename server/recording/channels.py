"""The channels of a session recording: topic names and their JSON Schemas (MCAP ``jsonschema`` encoding).

Every message is a JSON object on a channel whose schema is registered in the file, so Foxglove, Lichtblick
and PlotJuggler open a recording as it is. The poses use Foxglove's ``foxglove.PoseInFrame`` schema (the 3D
panel draws them); everything else is this service's own, named ``vrobot.*``. Every message carries
``time_s``: the service's monotonic clock since the session started [s] (the MCAP log time is the wall clock
at the session's start plus that time [ns]).

Topic prefixes, so that a reader finds them: ``operator/…`` (the operator's input as received, the target,
the object), ``joint/<robot>/…`` (measured joints, the 18 ms stream), ``command/<robot>/…`` (every joint and
gripper command sent), ``selection/…`` (every selection result and the published ``state``), ``event/…``
(the session start with the cell, transfer phases, holds and resumes, faults and their clearing, the
recording's own statistics).
"""

from __future__ import annotations

from typing import Any

OPERATOR_INPUT = "operator/input"
OPERATOR_SESSION = "operator/session"
OPERATOR_TARGET = "operator/target"
OPERATOR_OBJECT = "operator/object"
SELECTION_RESULT = "selection/result"
SELECTION_STATE = "selection/state"
EVENT_SESSION = "event/session"
EVENT_TRANSFER = "event/transfer"
EVENT_HOLD = "event/hold"
EVENT_FAULT = "event/fault"
EVENT_RECORDING = "event/recording"


def joint_measured(robot_id: str) -> str:
    """Topic of one arm's measured joints."""
    return f"joint/{robot_id}/measured"


def joint_command(robot_id: str) -> str:
    """Topic of one arm's joint commands."""
    return f"command/{robot_id}/joint"


def gripper_command(robot_id: str) -> str:
    """Topic of one arm's gripper commands (written when the command changes)."""
    return f"command/{robot_id}/gripper"


_NUM = {"type": "number"}
_NUM_OR_NULL = {"type": ["number", "null"]}
_STR_OR_NULL = {"type": ["string", "null"]}
_TIME = {"type": "number", "description": "service time since the session started [s]"}
_VEC6 = {"type": "array", "items": _NUM, "minItems": 6, "maxItems": 6, "description": "joints [rad]"}
_XYZ = {"type": "object", "properties": {"x": _NUM, "y": _NUM, "z": _NUM}}
_XYZW = {"type": "object", "properties": {"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM}}


def _object(name: str, properties: dict[str, Any], *, description: str) -> dict[str, Any]:
    return {
        "$schema": "http://json-schema.org/draft-07/schema#",
        "title": name,
        "description": description,
        "type": "object",
        "properties": properties,
    }


POSE_IN_FRAME = _object(
    "foxglove.PoseInFrame",
    {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"},
        "pose": {"type": "object", "properties": {"position": _XYZ, "orientation": _XYZW}},
        "time_s": _TIME,
    },
    description="A pose in the world frame [m], quaternion (Foxglove's x, y, z, w order)",
)

_ROBOT_EVALUATION = {
    "type": "object",
    "properties": {
        "grasp": {"type": ["integer", "null"]},
        "RJ": _NUM_OR_NULL,
        "Phi": _NUM_OR_NULL,
        "CR": _NUM_OR_NULL,
        "t_imp_s": _NUM_OR_NULL,
        "t_transf_s": _NUM_OR_NULL,
        "Av": _NUM_OR_NULL,
        "Reval": _NUM_OR_NULL,
        "dReval_dt": _NUM_OR_NULL,
        "Q": _NUM_OR_NULL,
        "available": {"type": "boolean"},
        "reason": _STR_OR_NULL,
        "min_distance_m": _NUM_OR_NULL,
        "nearest_obstacle": _STR_OR_NULL,
    },
}

SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    OPERATOR_INPUT: (
        "vrobot.OperatorInput",
        _object(
            "vrobot.OperatorInput",
            {
                "time_s": _TIME,
                "source": {"type": "string", "enum": ["websocket", "demo", "api"]},
                "text": {"type": "string", "description": "the message as received (docs/teleop-protocol.md)"},
                "accepted": {"type": "boolean"},
                "error_code": _STR_OR_NULL,
            },
            description="One operator message as received, and accepted or the error code it got",
        ),
    ),
    OPERATOR_SESSION: (
        "vrobot.OperatorSession",
        _object(
            "vrobot.OperatorSession",
            {
                "time_s": _TIME,
                "event": {"type": "string", "enum": ["claimed", "released"]},
                "reason": _STR_OR_NULL,
            },
            description="An operator took the operator slot or left it (leaving holds the Virtual Robot)",
        ),
    ),
    OPERATOR_TARGET: ("foxglove.PoseInFrame", POSE_IN_FRAME),
    OPERATOR_OBJECT: ("foxglove.PoseInFrame", POSE_IN_FRAME),
    "joint/measured": (
        "vrobot.JointState",
        _object(
            "vrobot.JointState",
            {"time_s": _TIME, "q": _VEC6},
            description="An arm's measured joints (its backend's latest feedback) at a command tick",
        ),
    ),
    "command/joint": (
        "vrobot.JointCommand",
        _object(
            "vrobot.JointCommand",
            {"time_s": _TIME, "q": _VEC6},
            description="A guarded joint command sent to an arm",
        ),
    ),
    "command/gripper": (
        "vrobot.GripperCommand",
        _object(
            "vrobot.GripperCommand",
            {"time_s": _TIME, "closed": {"type": "boolean"}},
            description="A gripper command sent to an arm (written when it changes)",
        ),
    ),
    SELECTION_RESULT: (
        "vrobot.SelectionResult",
        _object(
            "vrobot.SelectionResult",
            {
                "time_s": _TIME,
                "cycle": {"type": "integer"},
                "selected": _STR_OR_NULL,
                "hold_reason": _STR_OR_NULL,
                "A": _NUM,
                "compute_time_s": _NUM,
                "robots": {"type": "object", "additionalProperties": _ROBOT_EVALUATION},
            },
            description="Eqs. (1)-(13) of one selection cycle: per arm (its best grasp) RJ, Phi, CR, Av, "
            "Reval, Q and why it cannot be selected; the choice Rsel",
        ),
    ),
    SELECTION_STATE: (
        "vrobot.State",
        _object(
            "vrobot.State",
            {"time_s": _TIME, "state": {"type": "object", "description": "docs/teleop-protocol.md's state"}},
            description="The state message published to every client this selection cycle",
        ),
    ),
    EVENT_SESSION: (
        "vrobot.SessionStart",
        _object(
            "vrobot.SessionStart",
            {
                "time_s": _TIME,
                "cell": {"type": "object", "description": "the whole cell, every method parameter included"},
                "cell_source": _STR_OR_NULL,
                "wall_time_ns": {"type": "integer"},
                "selection_in_worker": {"type": "boolean"},
                "part": {"type": "integer"},
            },
            description="The cell file and every method parameter at start: a recording is self-contained",
        ),
    ),
    EVENT_TRANSFER: (
        "vrobot.TransferPhase",
        _object(
            "vrobot.TransferPhase",
            {
                "time_s": _TIME,
                "cycle": {"type": "integer"},
                "phase": {"type": "string"},
                "from": _STR_OR_NULL,
                "to": _STR_OR_NULL,
                "active": _STR_OR_NULL,
            },
            description="The handover's phase changed (or the active arm did)",
        ),
    ),
    EVENT_HOLD: (
        "vrobot.Hold",
        _object(
            "vrobot.Hold",
            {"time_s": _TIME, "held": {"type": "boolean"}, "latched": {"type": "boolean"}, "reason": _STR_OR_NULL},
            description="The Virtual Robot held (latched: until resume; else the core holds the object still) "
            "or resumed",
        ),
    ),
    EVENT_FAULT: (
        "vrobot.Fault",
        _object(
            "vrobot.Fault",
            {
                "time_s": _TIME,
                "robot_id": {"type": "string"},
                "reason": {"type": "string"},
                "cleared": {"type": "boolean"},
            },
            description="An arm faulted, or its fault cleared",
        ),
    ),
    EVENT_RECORDING: (
        "vrobot.RecordingStatistics",
        _object(
            "vrobot.RecordingStatistics",
            {
                "time_s": _TIME,
                "messages": {"type": "integer"},
                "dropped": {"type": "integer"},
                "bytes": {"type": "integer"},
            },
            description="The recorder's counts (every 10 s and at the end)",
        ),
    ),
}


def schema_for(topic: str) -> tuple[str, dict[str, Any]]:
    """(schema name, JSON Schema) of a topic; per-arm topics share one schema per kind."""
    if topic in SCHEMAS:
        return SCHEMAS[topic]
    kind, _, leaf = topic.partition("/")
    return SCHEMAS[f"{kind}/{leaf.rpartition('/')[2]}"]
