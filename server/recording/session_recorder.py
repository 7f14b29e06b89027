"""``SessionRecorder``: one MCAP file per service run, written by its own thread from a bounded buffer.

The service's loops call :meth:`SessionRecorder.record` (or the helpers of
:mod:`server.recording.service_recording`), which only appends a small dict to a bounded ``deque`` without
waiting: a full buffer drops the message and counts it (:attr:`RecordingStatus.dropped`); the 18 ms command loop
never waits for a disk. The writer thread is not woken per message (no condition variable: each wake-up
would take the GIL from the loop); it polls every ``POLL_PERIOD_S``, runs niced, and gives the GIL back after
each message it writes. The writer thread serialises each message to JSON, writes it with ``mcap.writer.Writer``
(zstd chunks) and calls the writer's ``flush()`` (end the chunk, write it out) at least every
``FLUSH_PERIOD_S``: a process killed with SIGKILL leaves a file that
:func:`server.recording.recording_reader.read_recording` reads up to its last flushed chunk (the summary at
the end is missing; the messages are all there up to that chunk).

A directory it cannot create or write, or a disk that fills, is logged once, shown in
:attr:`RecordingStatus.error` (``/api/health``) and stops the recording; the arms keep working. Files are
capped (:class:`RecordingLimits`): a file larger than ``max_file_bytes`` is finished and the run continues
in a next part (``…-part2.mcap``, the session's start message written again so that each part is
self-contained); at start and at each rotation the oldest recordings are deleted beyond ``keep_bytes`` in
total or older than ``keep_age_s``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from server.recording import channels
from server.recording.retention import RecordingLimits, enforce_retention

logger = logging.getLogger(__name__)

POLL_PERIOD_S = 0.05
"""The writer looks for new messages this often [s]."""
QUEUE_MESSAGES = 20_000
"""Messages buffered for the writer thread: ~50 s of the cell's full stream (2 arms × 55 Hz × 4 topics)."""
FLUSH_PERIOD_S = 1.0
"""The writer ends its chunk and writes it out at least this often [s]: what a SIGKILL can lose."""
CHUNK_BYTES = 256 * 1024
"""MCAP chunk size before compression [bytes]."""
WRITER_NICE = 10
"""The writer thread's nice value (the service's loops keep theirs)."""
STATISTICS_PERIOD_S = 10.0
"""An ``event/recording`` message with the counts this often [s]."""


@dataclass
class RecordingStatus:
    """What ``/api/health``, ``/api/recordings`` and the console show."""

    enabled: bool
    path: str | None = None
    """The file being written (the latest part) or None."""
    bytes: int = 0
    """Bytes written so far, all parts [bytes]."""
    messages: int = 0
    """Messages written."""
    dropped: int = 0
    """Messages dropped: the queue was full, or the recording had stopped on an error."""
    error: str | None = None
    """Why the recording stopped (unwritable directory, full disk), None while it works."""
    parts: list[str] = field(default_factory=list)


class SessionRecorder:
    """Records one run into ``directory`` (see module). ``clock`` is the service's monotonic clock [s]."""

    def __init__(
        self,
        directory: str | Path,
        *,
        limits: RecordingLimits | None = None,
        clock: Callable[[], float] = time.monotonic,
        wall_clock_ns: Callable[[], int] = time.time_ns,
        queue_size: int = QUEUE_MESSAGES,
        name: str | None = None,
        wait_when_full: bool = False,
    ) -> None:
        """``wait_when_full``: a full queue makes :meth:`record` wait instead of dropping: only for a session
        on simulated time (``vrobot replay``), which has no deadline and must record every message."""
        self.directory = Path(directory)
        self.limits = limits or RecordingLimits()
        self.clock = clock
        self._wall_clock_ns = wall_clock_ns
        self._buffer: deque[tuple[str, int, dict[str, Any]]] = deque()
        self._capacity = int(queue_size)
        self._stop_requested = False
        self._name = name
        self._thread: threading.Thread | None = None
        self._t0_s = 0.0
        self._t0_ns = 0
        self._session: dict[str, Any] | None = None
        self.status = RecordingStatus(enabled=True)
        self._wait_when_full = wait_when_full
        self._stopped = False

    @classmethod
    def disabled(cls) -> SessionRecorder:
        """A recorder that records nothing (``--no-record``): every call returns at once."""
        rec = cls(".", queue_size=1)
        rec.status = RecordingStatus(enabled=False)
        rec._stopped = True
        return rec

    @property
    def enabled(self) -> bool:
        return self.status.enabled

    @property
    def active(self) -> bool:
        """Messages are accepted (started, not stopped, no error)."""
        return self._thread is not None and not self._stopped and self.status.error is None

    def planned_path(self) -> Path:
        """The first part's path (``<directory>/<name>.mcap``)."""
        if self._name is None:
            stem = time.strftime("vrobot-%Y%m%d-%H%M%S", time.localtime(self._wall_clock_ns() / 1e9))
            self._name = next(
                n
                for n in (stem, *(f"{stem}-{i}" for i in range(2, 1000)))
                if not (self.directory / f"{n}.mcap").exists()
            )
        return self.directory / f"{self._name}.mcap"

    def log_time_ns(self, monotonic_s: float) -> int:
        """The MCAP log time of a moment of the service's clock [ns]: the session's wall-clock start plus the
        service time since it started."""
        return self._t0_ns + max(0, int((monotonic_s - self._t0_s) * 1e9))

    def time_s(self) -> float:
        """Service time since the session started [s] (what every message's ``time_s`` is)."""
        return self.clock() - self._t0_s

    # ------------------------------------------------------------------ producer side (the service's loops)

    def start(self, session: dict[str, Any]) -> None:
        """Open the first file and start the writer thread; ``session`` is the ``event/session`` message
        (the cell and every parameter). A failure to open is logged and shown in :attr:`status`."""
        if not self.enabled or self._thread is not None:
            return
        self._t0_s = self.clock()
        self._t0_ns = self._wall_clock_ns()
        self._session = dict(session)
        path = self.planned_path()
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            enforce_retention(self.directory, self.limits, keep=())
            stream = path.open("xb")
        except OSError as e:
            self._fail(f"cannot record into {self.directory}: {e.strerror or e}")
            self._stopped = True  # every later message counts as dropped
            return
        self.status.path = str(path)
        self.status.parts.append(str(path))
        self._thread = threading.Thread(target=self._run, args=(stream,), name="session-recorder", daemon=True)
        self._thread.start()
        self.record(channels.EVENT_SESSION, {**self._session, "part": 1, "wall_time_ns": self._t0_ns})
        logger.info("recording into %s", path)

    def record(self, topic: str, message: dict[str, Any], time_s: float | None = None) -> None:
        """Queue one message for ``topic`` (never waits: a full queue drops it and counts it).

        ``time_s``: the service's monotonic time of the message [s] (default: now)."""
        if self._stopped or self._thread is None:
            if self.enabled and self._thread is None and not self._stopped:
                return  # not started yet (start-up, or a test that does not start the service)
            if self.enabled:
                self.status.dropped += 1
            return
        t = (self.clock() if time_s is None else time_s) - self._t0_s
        message["time_s"] = t
        if len(self._buffer) >= self._capacity:
            if not self._wait_when_full:
                self.status.dropped += 1
                return
            while len(self._buffer) >= self._capacity and self._thread.is_alive():
                time.sleep(0.001)
        self._buffer.append((topic, self._t0_ns + max(0, int(t * 1e9)), message))  # atomic: no lock, no wake-up

    def stop(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, the final statistics and the MCAP summary; close the file (waits for the
        writer: call it from a thread other than the event loop's; at most ``timeout_s`` [s], without limit
        for a ``wait_when_full`` recorder, whose every message must reach the file)."""
        if self._thread is None or self._stopped:
            self._stopped = True
            return
        self._stopped = True
        self._stop_requested = True
        self._thread.join(None if self._wait_when_full else timeout_s)
        if self._thread.is_alive():
            logger.error("recording: the writer did not finish within %.0f s", timeout_s)

    # ------------------------------------------------------------------ writer thread

    def _fail(self, reason: str) -> None:
        if self.status.error is None:
            logger.error("recording stopped: %s; the service continues without recording", reason)
            self.status.error = reason

    def _statistics(self) -> dict[str, Any]:
        return {"messages": self.status.messages, "dropped": self.status.dropped, "bytes": self.status.bytes}

    def _run(self, stream: BinaryIO) -> None:
        # below the service's loops on the CPU (Linux: a thread is a task with its own nice value), as the
        # selection worker process is
        if not self._wait_when_full:  # on simulated time there is no loop to protect
            with contextlib.suppress(OSError, AttributeError):
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), WRITER_NICE)
        part = _McapPart(stream)
        last_flush_s = last_stats_s = time.monotonic()
        finished = False
        try:
            while True:
                try:
                    item: tuple[str, int, dict[str, Any]] | None = self._buffer.popleft()
                except IndexError:
                    if self._stop_requested:
                        break  # drained; the final statistics are written below
                    item = None
                    time.sleep(POLL_PERIOD_S)
                if item is not None:
                    if self.status.error is not None:
                        self.status.dropped += 1
                        continue
                    topic, log_time_ns, message = item
                    try:
                        part.write(topic, log_time_ns, message)
                        self.status.messages += 1
                        # give the GIL back after every message: a thread waiting for it (the command loop)
                        # would otherwise wait up to the interpreter's switch interval (5 ms) behind a backlog
                        if not self._wait_when_full:
                            time.sleep(0)
                    except OSError as e:
                        self._fail(f"writing {self.status.path}: {e.strerror or e}")
                        continue
                    except (TypeError, ValueError) as e:  # a NaN or an object JSON cannot hold: that message
                        self.status.dropped += 1
                        logger.warning("recording: %s message dropped: %s", topic, e)
                now = time.monotonic()
                if self.status.error is None and now - last_flush_s >= FLUSH_PERIOD_S:
                    try:
                        part.flush()
                    except OSError as e:
                        self._fail(f"writing {self.status.path}: {e.strerror or e}")
                    last_flush_s = now
                    self.status.bytes = self._bytes_before + part.bytes
                    if part.bytes >= self.limits.max_file_bytes:
                        part = self._rotate(part)
                if now - last_stats_s >= STATISTICS_PERIOD_S and self.status.error is None:
                    last_stats_s = now
                    stats = self._statistics()
                    stats["time_s"] = self.time_s()
                    part.write(channels.EVENT_RECORDING, self._t0_ns + int(stats["time_s"] * 1e9), stats)
            if self.status.error is None:
                stats = self._statistics()
                stats["time_s"] = self.time_s()
                part.write(channels.EVENT_RECORDING, self._t0_ns + int(stats["time_s"] * 1e9), stats)
                part.finish()
                finished = True
                self.status.bytes = self._bytes_before + part.bytes
        except Exception as e:  # never let a recording bug reach the service; it is logged and shown
            logger.exception("recording writer failed")
            self._fail(f"writer failed: {e!r}")
        finally:
            if not finished:
                part.close()

    _bytes_before = 0

    def _rotate(self, part: _McapPart) -> _McapPart:
        """Finish this part; continue in the next one (the session message again: each part stands alone)."""
        part.finish()
        self._bytes_before += part.bytes
        n = len(self.status.parts) + 1
        path = self.directory / f"{self.planned_path().stem}-part{n}.mcap"
        try:
            enforce_retention(self.directory, self.limits, keep=(Path(self.status.parts[-1]),))
            stream = path.open("xb")
        except OSError as e:
            self._fail(f"cannot open {path}: {e.strerror or e}")
            return _McapPart(None)
        self.status.path = str(path)
        self.status.parts.append(str(path))
        logger.info("recording continues in %s", path)
        new = _McapPart(stream)
        assert self._session is not None
        t = self.time_s()
        new.write(
            channels.EVENT_SESSION,
            self._t0_ns + int(t * 1e9),
            {**self._session, "part": n, "wall_time_ns": self._t0_ns, "time_s": t},
        )
        return new


class _McapPart:
    """One open MCAP file: schemas and channels registered on first use."""

    def __init__(self, stream: BinaryIO | None) -> None:
        from mcap.writer import CompressionType, Writer

        self._stream = stream
        self._writer = None
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._final_bytes = 0
        if stream is not None:
            self._writer = Writer(stream, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
            self._writer.start(profile="", library="vrobot session recorder")
            stream.flush()

    @property
    def bytes(self) -> int:
        """Bytes written to this part [bytes]."""
        if self._stream is None or self._stream.closed:
            return self._final_bytes
        return int(self._stream.tell())

    def write(self, topic: str, log_time_ns: int, message: dict[str, Any]) -> None:
        if self._writer is None:
            return
        channel = self._channels.get(topic)
        if channel is None:
            schema_name, schema = channels.schema_for(topic)
            schema_id = self._schemas.get(schema_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(
                    name=schema_name, encoding="jsonschema", data=json.dumps(schema).encode()
                )
                self._schemas[schema_name] = schema_id
            channel = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id)
            self._channels[topic] = channel
        data = json.dumps(message, allow_nan=False, default=_json_default).encode()
        self._writer.add_message(channel_id=channel, log_time=log_time_ns, data=data, publish_time=log_time_ns)

    def flush(self) -> None:
        if self._writer is not None and self._stream is not None:
            self._writer.flush()

    def finish(self) -> None:
        if self._writer is not None and self._stream is not None:
            self._writer.finish()
            self._stream.flush()
            self._final_bytes = int(self._stream.tell())
            self._stream.close()
            self._writer = None

    def close(self) -> None:
        if self._stream is not None:
            with contextlib.suppress(OSError):
                self._stream.close()


def _json_default(x: Any) -> Any:
    """numpy scalars and arrays, and non-finite floats (JSON has none: null)."""
    if hasattr(x, "tolist"):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not JSON serialisable")


def finite_or_none(x: float | None) -> float | None:
    """A float for JSON: None when absent or non-finite (JSON has no inf/NaN)."""
    return None if x is None or not math.isfinite(x) else float(x)


__all__ = ["RecordingStatus", "SessionRecorder", "finite_or_none"]
