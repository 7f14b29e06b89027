"""The REST API's response models (``response_model`` of every route) and its documented error responses.

Every route declares the status codes it can answer besides 200 (:data:`UNAUTHORIZED`, :data:`NOT_FOUND`,
:data:`CONFLICT`, :data:`BAD_REQUEST` for a body; FastAPI adds 422 to the routes that take parameters), so
the OpenAPI at ``/openapi.json`` is the whole contract: ``python -m scripts.openapi_conformance`` (and
``tests/server/test_openapi_conformance.py``) run schemathesis's every check against it.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from config.schema import Pose


class _Response(BaseModel):
    model_config = ConfigDict(extra="forbid")


class HTTPErrorOut(_Response):
    """FastAPI's error body: ``detail`` is a sentence, or the protocol's ``error`` message (409)."""

    detail: str | dict[str, Any]


UNAUTHORIZED: dict[int | str, dict[str, Any]] = {
    401: {"model": HTTPErrorOut, "description": "No operator token, or the wrong one (`Authorization: Bearer`)"}
}
BAD_REQUEST: dict[int | str, dict[str, Any]] = {
    400: {"model": HTTPErrorOut, "description": "The body is not JSON (FastAPI's parser refused it)"}
}
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": HTTPErrorOut, "description": "No such name"}}
CONFLICT: dict[int | str, dict[str, Any]] = {
    409: {"model": HTTPErrorOut, "description": "Refused while unsafe: `detail` is the `cannot_resume` error"}
}


class HoldStateOut(_Response):
    """After ``POST /api/hold`` or ``/api/resume``."""

    held: bool
    reason: str | None
    """Why it is held (null when not)."""


class BackendOut(_Response):
    """A robot's backend as the service sees it."""

    kind: str
    """``sim`` or ``val3``."""
    connected: bool
    faulted: bool
    reason: str | None
    feedback_age_s: float | None
    """Age of the last joint feedback [s]; null before the first."""
    in_motion: bool | None


class FaultEventOut(_Response):
    """One fault (``cleared`` false) or its clearing."""

    age_s: float
    """How long ago [s]."""
    reason: str
    cleared: bool


class RobotInfoOut(_Response):
    """``GET /api/robots/{id}``: joints, limits, backend status and the fault log (latest last)."""

    id: str
    q: list[float] | None = Field(min_length=6, max_length=6)
    """Measured joints [rad]; null before the first feedback."""
    q_lower: list[float] = Field(min_length=6, max_length=6)
    """[rad]."""
    q_upper: list[float] = Field(min_length=6, max_length=6)
    """[rad]."""
    v_max: list[float] = Field(min_length=6, max_length=6)
    """Joint speed limits [rad/s]."""
    gripper: str
    backend: BackendOut
    fault: str | None
    fault_log: list[FaultEventOut]


class HistorySampleOut(_Response):
    """One selection cycle's indices (null when not finite or not evaluated)."""

    time: float
    """Monotonic [s]."""
    RJ: float | None
    Phi: float | None
    CR: float | None
    Reval: float | None
    Q: float | None


class HistoryOut(_Response):
    """``GET /api/robots/{id}/history``: the last minute, one sample per selection cycle."""

    id: str
    period_s: float
    """T_s [s]."""
    samples: list[HistorySampleOut]


class PercentilesOut(_Response):
    """Of recent samples [ms]: on a shared host the p99 is the host's, p50 and p90 the service's own."""

    p50: float
    p90: float
    p99: float


class RecordingStatusOut(_Response):
    """The session recording (``server/recording/``) as ``/api/health`` and ``/api/recordings`` show it."""

    enabled: bool
    path: str | None
    """The file being written (the latest part), null when not recording."""
    bytes: int
    """Bytes written so far, all parts [bytes]."""
    messages: int
    dropped: int
    """Messages dropped: the queue was full, or the recording stopped on an error."""
    error: str | None
    """Why the recording stopped (unwritable directory, full disk), null while it works."""
    parts: list[str]


class RecordingFileOut(_Response):
    """One MCAP file of the recording directory."""

    name: str
    bytes: int
    modified_unix_s: float
    recording: bool
    """It is the file being written now."""


class RecordingsOut(_Response):
    """``GET /api/recordings``."""

    directory: str | None
    status: RecordingStatusOut
    files: list[RecordingFileOut]
    """Newest first."""


class HealthOut(_Response):
    """``GET /api/health``: liveness and the loops' timing."""

    ok: bool
    core: str
    """``loaded`` or why the core is not."""
    held: bool
    reason: str | None
    faults: dict[str, str]
    clients: int
    operator_connected: bool
    cycle: int
    command_ticks: int
    command_missed: int
    command_jitter_p99_ms: float | None
    command_jitter_ms: PercentilesOut | None
    selection_missed: int
    selection_compute_p99_ms: float | None
    selection_compute_ms: PercentilesOut | None
    latency_p99_ms: float | None
    latency_ms: PercentilesOut | None
    recording: RecordingStatusOut


class ObstacleMovedOut(_Response):
    """``PUT /api/obstacles/{name}``: the pose the scene takes at the next cycle."""

    name: str
    pose: Pose


__all__ = [
    "BAD_REQUEST",
    "CONFLICT",
    "NOT_FOUND",
    "UNAUTHORIZED",
    "BackendOut",
    "FaultEventOut",
    "HTTPErrorOut",
    "HealthOut",
    "HistoryOut",
    "HistorySampleOut",
    "HoldStateOut",
    "ObstacleMovedOut",
    "PercentilesOut",
    "RecordingFileOut",
    "RecordingStatusOut",
    "RecordingsOut",
    "RobotInfoOut",
]
