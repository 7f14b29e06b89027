"""`vrobot replay`: deterministic, overrides change the method, the replay is itself a recording."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli import main
from server.recording import read_recording
from server.replay.replay_session import parse_overrides, replay
from server.replay.session_summary import summarize
from tests.server.recording.scripted_recording import record_scripted


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return record_scripted(tmp_path_factory.mktemp("replay") / "session.mcap", seconds=10.0)


def test_the_same_file_replays_to_the_same_summary_twice(
    recording: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["replay", str(recording), "--json"]) == 0
    first = capsys.readouterr().out
    assert main(["replay", str(recording), "--json"]) == 0
    second = capsys.readouterr().out
    assert first == second
    summary = json.loads(first)
    assert summary["cycles"] >= 60
    assert summary["duration_s"] == pytest.approx(10.0, abs=0.2)
    recorded = summarize(read_recording(recording))
    # the replay of a simulated session is that session: the same transfers at the same cycles
    assert [t["switch_cycle"] for t in summary["transfer_list"]] == [
        t["switch_cycle"] for t in recorded["transfer_list"]
    ]


def test_an_override_reaches_the_replayed_method(recording: Path, tmp_path: Path) -> None:
    out = tmp_path / "k25.mcap"
    replayed = replay(
        read_recording(recording), overrides=parse_overrides(["method.selection.hysteresis_k=2.5"]), record_to=out
    )
    assert replayed.session["cell"]["method"]["selection"]["hysteresis_k"] == 2.5
    assert out.exists()
    assert read_recording(out).counts["operator/input"] == read_recording(recording).counts["operator/input"]


def test_bad_overrides_are_refused_with_the_reason(recording: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ValueError, match=r"expected section\.name=value"):
        parse_overrides(["hysteresis"])
    assert main(["replay", str(recording), "--set", "method.selection.no_such_thing=1"]) == 2
    assert "no_such_thing" in capsys.readouterr().err
