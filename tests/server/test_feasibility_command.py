"""`vrobot feasibility CELL TASK`: the windows, the chain and the limit, as text, JSON and a PNG."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli import main


def test_json_report_of_a_quarter_turn(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["feasibility", "inspection", "turn-z", "--length-deg", "90", "--step", "1", "--json", "--no-max-rate"]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["cell"] == "inspection"
    assert d["task"] == "turn-z"
    assert d["unit"] == "deg"
    assert d["length"] == pytest.approx(90.0)
    assert d["grasps"] == 8  # six faces at 0°, ±x also at 90°
    # the straight leg 0.07 m at 0.5 m/s + 0.01 m at 0.1 m/s, close, two T_c both holding, open, the 31 mm retreat
    assert d["handover_s"]["total"] == pytest.approx(0.07 / 0.5 + 0.01 / 0.1 + 0.25 + 0.036 + 0.2 + 0.031 / 0.5)
    assert d["chain"][0]["robot"] == "R1"
    assert d["chain"][0]["handover_start"] is None
    assert d["complete"]
    assert d["limit"] == pytest.approx(90.0)
    # R1 starts on its own face −y, and the windows name why they end
    r1 = d["windows"]["R1 -y"]
    assert r1[0]["hold"][0] == 0.0
    assert all(w["ends"] or w["hold"][1] == 90.0 for w in r1)


def test_text_table_and_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "w.png"
    args = ["feasibility", "pipe", "orbit-turning", "--rate", "0.3", "--length-deg", "360", "--png", str(png)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "hold windows on one IK branch" in out
    assert "limit at 0.3 rad/s:" in out
    assert "whole task" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_input_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["feasibility", "inspection", "spin"]) == 2
    assert "unknown task 'spin'" in capsys.readouterr().err
    assert main(["feasibility", "inspection", "turn+z", "--rate", "0"]) == 2
    assert "--rate must be positive" in capsys.readouterr().err
    assert main(["feasibility", "inspection", "turn+z", "--jaw-angles", "90"]) == 2
    assert "start with 0" in capsys.readouterr().err
