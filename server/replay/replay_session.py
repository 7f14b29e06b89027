"""``replay``: a recorded session's operator input re-driven through the service's own ticks on simulated time.

The cell and every method parameter come from the recording's ``event/session`` message (``overrides``
replace some, e.g. ``{"selection": {"hysteresis_k": 1.5}}``); a
:class:`~server.simulation.simulated_session.SimulatedSession` runs the service on the simulated cell, and
before each command tick every recorded ``operator/input`` message whose time has come is sent as the text
it was received as (accepted or refused then, it is judged again now), and ``operator/session`` events claim
or release the operator slot (a release holds, as the operator's disconnection did). The replay is recorded
like a live run (an MCAP file, every message: the recorder waits instead of dropping on simulated time) and
summarised from that file by the same code as the live recording, so the two compare field by field.

Deterministic: the simulated clock, the evaluator in this process, the planners' fixed seeds and their
budgets counted in iterations (:class:`~robots.planning.planning_budget.CountingClock`, not the host's
seconds); the same file and overrides give the same summary.
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from config.schema import CellConfig
from robots.planning.planning_budget import CountingClock, use_planning_clock
from server.recording import channels
from server.recording.recording_reader import Recording, read_recording
from server.recording.service_recording import ServiceRecording
from server.recording.session_recorder import SessionRecorder
from server.simulation.simulated_session import SimulatedSession

logger = logging.getLogger(__name__)

PLANNING_STEP_S = 0.001
"""In a replay, each reading of the planners' clock counts as this much time [s] (about one RRT-Connect
iteration here, ``bench_joint_path_planner``): a planning budget is a number of iterations, whatever the host's
load, so that a replay is deterministic."""


def parse_overrides(assignments: list[str]) -> dict[str, Any]:
    """``["method.selection.hysteresis_k=1.5", …]`` → ``{"selection": {"hysteresis_k": 1.5}}`` (the
    ``method.`` prefix optional; values parsed as YAML scalars: numbers, true/false, null, strings)."""
    import yaml

    out: dict[str, Any] = {}
    for item in assignments:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set {item!r}: expected section.name=value")
        path = key.strip().split(".")
        if path[0] == "method":
            path = path[1:]
        if len(path) < 2:
            raise ValueError(f"--set {item!r}: name a method parameter, e.g. method.selection.hysteresis_k=1.5")
        node = out
        for part in path[:-1]:
            node = node.setdefault(part, {})
        node[path[-1]] = yaml.safe_load(value)
    return out


def recorded_cell(recording: Recording) -> CellConfig:
    """The cell the recorded session ran on (every parameter as it was at start)."""
    return CellConfig.model_validate(recording.session["cell"])


def record_simulated_session(session: SimulatedSession, out: Path, *, cell_source: str | None) -> None:
    """Record ``session`` into ``out`` (an MCAP file) from now on; stop it with
    ``session.service.recording.stop()``. On simulated time the recorder waits rather than drops."""
    recorder = SessionRecorder(out.parent, name=out.stem, clock=session.clock, wait_when_full=True)
    session.service.recording = ServiceRecording(recorder)
    session.service.recording.start(session.service, cell_source=cell_source)


def replay(
    recording: Recording,
    *,
    overrides: Mapping[str, Any] | None = None,
    record_to: str | Path | None = None,
) -> Recording:
    """Replay ``recording`` (see module); return the replay's own recording (written to ``record_to``, else
    to a temporary file that is deleted)."""
    cell = recorded_cell(recording)
    events = sorted(
        [(m["time_s"], 0, i, "input", m) for i, m in enumerate(recording.topic(channels.OPERATOR_INPUT))]
        + [(m["time_s"], 1, i, "session", m) for i, m in enumerate(recording.topic(channels.OPERATOR_SESSION))],
        key=lambda e: (e[0], e[1], e[2]),
    )
    end_s = max((m["time_s"] for m in recording.topic(channels.SELECTION_STATE)), default=recording.duration_s)
    # the planners' budgets counted in iterations, not host seconds: the same on a loaded host as on an idle one
    use_planning_clock(CountingClock(PLANNING_STEP_S))
    try:
        return _replay(recording, cell, events, end_s, overrides, record_to)
    finally:
        use_planning_clock(None)


def _replay(
    recording: Recording,
    cell: CellConfig,
    events: list[tuple[float, int, int, str, dict[str, Any]]],
    end_s: float,
    overrides: Mapping[str, Any] | None,
    record_to: str | Path | None,
) -> Recording:
    with tempfile.TemporaryDirectory(prefix="vrobot-replay-") as tmp:
        out = Path(record_to) if record_to is not None else Path(tmp) / "replay.mcap"
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.exists():
            out.unlink()
        # the selection starts when the recorded one did (a live service's waits for its worker process), in
        # the same phase of the command ticks
        tc = cell.method.timing.comm_period_s
        per = max(1, round(cell.method.timing.selection_period_s / tc))
        first_s = min((m["time_s"] for m in recording.topic(channels.SELECTION_STATE)), default=0.0)
        first_tick = max(0, round(first_s / tc) - 1)  # the tick whose step ends at first_s
        offset = (first_tick - (per - 1)) % per
        with SimulatedSession(
            cell,
            method_overrides=overrides,
            resume=False,
            selection_offset=offset,
            selection_start_s=first_s - tc / 2,
        ) as session:
            svc = session.service
            record_simulated_session(session, out, cell_source=f"replay of {recording.path}")
            pending = iter(events)
            upcoming = next(pending, None)

            def feed(s: SimulatedSession) -> None:
                nonlocal upcoming
                while upcoming is not None and upcoming[0] <= s.now_s:
                    _, _, _, kind, msg = upcoming
                    if kind == "input":
                        s.send(msg["text"])
                    elif msg["event"] == "claimed" and svc.operator is None:
                        svc.claim_operator(s)
                    elif msg["event"] == "released" and svc.operator is not None:
                        svc.release_operator(svc.operator, reason=msg.get("reason") or "operator disconnected")
                    upcoming = next(pending, None)

            while upcoming is not None or session.now_s < end_s:  # every input, and as long as the recording
                session.step(before_command=feed)
            svc.recording.stop()
        result = read_recording(out)
    return result


__all__ = ["parse_overrides", "record_simulated_session", "recorded_cell", "replay"]
