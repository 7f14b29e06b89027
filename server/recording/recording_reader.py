"""Reading a session recording back: every message by topic, also from a file whose writer was killed.

A finished file is read through its records in order (``mcap.stream_reader.StreamReader``); a file without
its summary (the process was killed) is read the same way up to the last complete record, and
:attr:`Recording.truncated` says so.
"""

from __future__ import annotations

import json
import logging
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from server.recording import channels

logger = logging.getLogger(__name__)


class RecordingError(ValueError):
    """The file is not a session recording (not MCAP, or no ``event/session`` message)."""

    def __init__(self, path: str | Path, reason: str) -> None:
        super().__init__(f"{path}: {reason}")
        self.path = str(path)
        self.reason = reason


@dataclass
class Recording:
    """The messages of one recording, in log-time order per topic."""

    path: str
    messages: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    """topic → its messages (decoded JSON; each has ``time_s`` [s])."""
    schemas: dict[str, str] = field(default_factory=dict)
    """topic → schema name."""
    truncated: bool = False
    """The file ends without its footer (the writer was killed): read up to its last complete chunk."""
    error: str | None = None
    """What stopped the reading of a truncated file."""

    @property
    def counts(self) -> dict[str, int]:
        """topic → number of messages."""
        return {t: len(m) for t, m in sorted(self.messages.items())}

    def topic(self, name: str) -> list[dict[str, Any]]:
        return self.messages.get(name, [])

    @property
    def session(self) -> dict[str, Any]:
        """The ``event/session`` message (the cell and every parameter at start)."""
        s = self.topic(channels.EVENT_SESSION)
        if not s:
            raise RecordingError(self.path, "no event/session message (not a vrobot session recording)")
        return s[0]

    @property
    def duration_s(self) -> float:
        return max((m[-1]["time_s"] for m in self.messages.values() if m), default=0.0)


def read_recording(path: str | Path, *, topics: set[str] | None = None) -> Recording:
    """Every message of ``path`` (or of ``topics`` only); raises :class:`RecordingError` if not MCAP."""
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    rec = Recording(path=str(path))
    schema_names: dict[int, str] = {}
    topic_of: dict[int, str] = {}
    footer = False
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schema_names[record.id] = record.name
                elif isinstance(record, Channel):
                    topic_of[record.id] = record.topic
                    rec.schemas[record.topic] = schema_names.get(record.schema_id, "")
                elif isinstance(record, Message):
                    topic = topic_of.get(record.channel_id)
                    if topic is None or (topics is not None and topic not in topics):
                        continue
                    rec.messages.setdefault(topic, []).append(json.loads(record.data))
                elif isinstance(record, Footer):
                    footer = True
        except Exception as e:  # a killed writer leaves a partial record: keep what came before it
            if not rec.messages and not schema_names:
                raise RecordingError(path, f"not an MCAP file: {e}") from None
            rec.error = f"{type(e).__name__}: {e}"
    rec.truncated = not footer
    if rec.truncated:
        logger.info("%s has no footer (its writer stopped): read up to its last chunk", path)
    for msgs in rec.messages.values():
        msgs.sort(key=lambda m: m.get("time_s", 0.0))
    return rec


def channel_counts(path: str | Path) -> Counter[str]:
    """topic → message count, from the file's records (the ``mcap`` reader)."""
    return Counter(read_recording(path).counts)


__all__ = ["Recording", "RecordingError", "channel_counts", "read_recording"]
