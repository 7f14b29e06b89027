"""The recorder alone: a full queue drops and counts, never waits; files read back; caps rotate and delete."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from server.recording import channels, read_recording
from server.recording.retention import RecordingLimits, enforce_retention
from server.recording.session_recorder import SessionRecorder, _McapPart


def _session() -> dict[str, Any]:
    return {"cell": {"name": "test"}, "cell_source": None, "selection_in_worker": False}


def test_messages_read_back_with_their_channels_and_schemas(tmp_path: Path) -> None:
    rec = SessionRecorder(tmp_path, name="run")
    rec.start(_session())
    for i in range(500):
        rec.record(channels.joint_measured("R1"), {"q": [0.001 * i] * 6})
        rec.record(
            channels.OPERATOR_INPUT, {"source": "websocket", "text": f"{i}", "accepted": True, "error_code": None}
        )
    rec.stop()
    r = read_recording(tmp_path / "run.mcap")
    assert not r.truncated
    assert r.counts["joint/R1/measured"] == 500
    assert [m["text"] for m in r.topic("operator/input")] == [str(i) for i in range(500)]
    assert r.schemas["joint/R1/measured"] == "vrobot.JointState"
    assert r.session["cell"] == {"name": "test"}
    assert r.topic("event/recording")[-1]["dropped"] == 0
    assert rec.status.messages == 1 + 1000
    assert rec.status.dropped == 0


def test_a_full_queue_drops_and_counts_without_waiting(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The writer is stuck on a slow disk: the producer never waits, the queue holds what it can, the rest is
    dropped and counted; once the disk answers, everything queued is written."""
    in_write = threading.Event()
    release = threading.Event()
    real_write = _McapPart.write

    def slow_write(self: _McapPart, topic: str, t: int, message: dict[str, Any]) -> None:
        in_write.set()
        release.wait(10.0)
        real_write(self, topic, t, message)

    monkeypatch.setattr(_McapPart, "write", slow_write)
    rec = SessionRecorder(tmp_path, name="run", queue_size=50)
    rec.start(_session())  # the writer takes event/session off the queue and blocks writing it
    assert in_write.wait(5.0)
    t0 = time.monotonic()
    for i in range(80):
        rec.record(channels.joint_measured("R1"), {"q": [float(i)] * 6})
    elapsed = time.monotonic() - t0
    assert rec.status.dropped == 30, "50 fit in the queue, 30 are dropped"
    assert elapsed < 1.0, "recording never waits for the writer"
    release.set()
    rec.stop()
    r = read_recording(tmp_path / "run.mcap")
    assert [m["q"][0] for m in r.topic("joint/R1/measured")] == [float(i) for i in range(50)]
    assert r.topic("event/recording")[-1]["dropped"] == 30


def test_an_unwritable_directory_is_an_error_not_an_exception(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    rec = SessionRecorder(blocker / "runs")
    rec.start(_session())  # logged, shown, never raised
    assert rec.status.error is not None
    assert "cannot record" in rec.status.error
    rec.record(channels.joint_measured("R1"), {"q": [0.0] * 6})
    assert rec.status.dropped == 1
    rec.stop()


def test_a_file_over_its_cap_continues_in_a_self_contained_next_part(tmp_path: Path) -> None:
    rec = SessionRecorder(tmp_path, name="run", limits=RecordingLimits(max_file_bytes=20_000))
    rec.start(_session())
    for i in range(3000):
        rec.record(channels.joint_measured("R1"), {"q": [i * 1e-3 + k for k in range(6)]})
        if i % 500 == 0:
            time.sleep(1.2)  # the writer flushes (and checks the cap) at least every second
    rec.stop()
    parts = rec.status.parts
    assert len(parts) >= 2
    total = 0
    for p in parts:
        r = read_recording(p)
        assert not r.truncated
        assert r.session["cell"] == {"name": "test"}
        total += r.counts.get("joint/R1/measured", 0)
    assert total == 3000


def test_retention_deletes_the_oldest_beyond_the_caps(tmp_path: Path) -> None:
    now = time.time()
    for i, age_days in enumerate((40, 3, 2, 1)):
        p = tmp_path / f"r{i}.mcap"
        p.write_bytes(b"x" * 1000)
        os.utime(p, (now - age_days * 86400, now - age_days * 86400))
    (tmp_path / "notes.txt").write_text("kept")
    deleted = enforce_retention(tmp_path, RecordingLimits(keep_bytes=2500, keep_age_s=30 * 86400))
    assert [p.name for p in deleted] == ["r0.mcap", "r1.mcap"]  # too old, then the oldest beyond 2500 B
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "r2.mcap", "r3.mcap"]


def test_the_mcap_packages_reader_lists_the_channels_and_counts(tmp_path: Path) -> None:
    from server.recording.recording_info_command import channel_table

    rec = SessionRecorder(tmp_path, name="run")
    rec.start(_session())
    for _ in range(7):
        rec.record(channels.joint_command("R2"), {"q": [0.0] * 6})
    rec.stop()
    table = channel_table(str(tmp_path / "run.mcap"))
    assert "finished file (mcap summary)" in table
    line = next(x for x in table.splitlines() if "command/R2/joint" in x)
    assert line.split()[1:] == ["vrobot.JointCommand", "7"]
