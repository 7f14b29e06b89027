"""`vrobot tune`: every trial replays the sessions; the table, the choice, a cell file with it."""

from __future__ import annotations

from pathlib import Path

import pytest

from config.loader import load_cell
from server.cli import main
from server.tuning.hysteresis_tuning import session_cost
from tests.server.recording.scripted_recording import record_scripted


def _summary(**kw: float) -> dict[str, float]:
    base = {
        "transfers": 2,
        "transfers_aborted": 0,
        "late_transfer_holds": 0,
        "time_held_s": 0.0,
        "min_clearance_m": 0.05,
        "clearance_margin_m": 0.02,
    }
    return {**base, **kw}


def test_the_objective_prefers_fewer_transfers_but_never_a_late_one_or_a_clearance_below_the_margin() -> None:
    assert session_cost(_summary(transfers=1)) < session_cost(_summary(transfers=2))
    assert session_cost(_summary(transfers=1, late_transfer_holds=1)) > session_cost(_summary(transfers=10))
    assert session_cost(_summary(transfers=1, min_clearance_m=0.015)) > session_cost(_summary(transfers=30))


@pytest.mark.slow
def test_tune_writes_a_cell_with_the_chosen_values(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    session = record_scripted(tmp_path / "s.mcap", seconds=4.0)
    out = tmp_path / "tuned.yaml"
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    assert main(["tune", str(session), "--trials", "2", "--storage", storage, "--write", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "chosen (trial" in printed
    assert "2 trials over 1 sessions" in printed
    cell = load_cell(out)
    assert 1.0 <= cell.method.selection.hysteresis_k <= 3.0
    assert cell.method.selection.a_min <= cell.method.selection.a_max
