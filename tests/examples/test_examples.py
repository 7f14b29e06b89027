"""The examples run as a user would run them, and print what they promise."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("cell", ["inspection", "pipe"])
def test_one_selection_cycle_prints_every_robots_indices(cell: str) -> None:
    out = subprocess.run(
        [sys.executable, str(REPO / "examples" / "one_selection_cycle.py"), cell],
        cwd=REPO,
        env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=240,
        check=True,
    ).stdout
    lines = out.splitlines()
    assert lines[0].startswith("selected: R")
    assert lines[1].split()[:7] == ["robot", "grasp", "RJ", "Phi", "CR", "Reval", "Q"]
    assert {line.split()[0] for line in lines[2:]} == {"R1", "R2"}
