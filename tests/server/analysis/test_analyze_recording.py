"""`vrobot analyze` on a recorded session: a scripted operator whose fastest component is 1.3 Hz comes out at
the paper's 0.144 s; the plots are written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli import main
from tests.server.recording.scripted_recording import record_scripted


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return record_scripted(tmp_path_factory.mktemp("analyze") / "op13.mcap", seconds=16.0)


def test_an_operator_with_a_13_hz_component_gives_0144_s(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["analyze", str(recording), "--json", "--plots", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    # within the Hann window's main lobe (± 2 bins of 1/16 s); the period it implies is exactly the paper's
    assert out["highest_frequency_hz"] == pytest.approx(1.3, abs=2 / 16.0)
    assert out["selection_period_s"] == pytest.approx(0.144)
    assert out["operator_linear"]["highest_frequency_hz"] == out["highest_frequency_hz"]
    assert set(out["joints"]) == {"R1", "R2"}
    for png in out["plots"]:
        assert Path(png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_file_that_is_not_a_recording_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "x.mcap"
    bad.write_text("not mcap")
    assert main(["analyze", str(bad)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
