"""``vrobot check-cell`` and ``vrobot indices`` as a user runs them: output and exit codes."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from config.loader import resolve_cell_path
from server.cli import main as vrobot


def _cell_file(tmp_path: Path, edit: object = None) -> Path:
    data = yaml.safe_load(resolve_cell_path("inspection").read_text(encoding="utf-8"))
    if callable(edit):
        edit(data)
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_check_cell_prints_reach_per_arm_and_grasp_for_a_valid_cell(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert vrobot(["check-cell", str(_cell_file(tmp_path)), "--no-oracle"]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if line.strip().startswith(("R1 ", "R2 "))]
    assert len(rows) == 12  # 2 arms × 6 grasps
    reached = {(r[0], r[1]) for r in rows if r[3] == "yes"}
    # the inspection cell: each arm holds the cube from its own side at the initial pose
    assert reached == {("R1", "3"), ("R2", "2")}
    assert "handover possible at the initial pose" in out
    assert "what the cell can do" not in out  # --no-oracle


def test_check_cell_prints_what_the_inspection_cell_can_do_with_the_oracle(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert vrobot(["check-cell", "inspection", "--quick"]) == 0
    out = capsys.readouterr().out
    assert "what the cell can do" in out
    rows = {
        line.split()[0]: line.split()[1:]
        for line in out.splitlines()
        if line.strip().startswith(("turn", "orbit", "carry"))
    }
    # the turns about the three axes and the carry; no orbit (the camera stand is not beside the cube)
    assert set(rows) == {"turn+x", "turn-x", "turn+y", "turn-y", "turn+z", "turn-z", "carry"}

    def pair(task: str) -> str:
        return rows[task][2].rstrip(",")

    def alone(task: str) -> list[str]:
        cols = " ".join(rows[task]).split("handover")[1].split()[1:]  # after "N handover(s)"
        return [c for c in cols if c != "deg"]

    # README's oracle table: the y- and z-turns are done whole by chained handovers (8 grasps), x stops at 87°
    for task in ("turn+y", "turn-y", "turn+z", "turn-z"):
        assert pair(task) == "all", task
        assert all(a != "all" and float(a) < 360.0 for a in alone(task)), task  # one arm alone: not even a turn
    for task in ("turn+x", "turn-x"):
        assert 80.0 <= float(pair(task)) <= 90.0, task
    assert "rad/s" in rows["turn+z"][1]
    assert rows["turn+z"][0] == "0.25"
    assert "oracle:" in out


def test_check_cell_orbits_the_pipe_in_the_pipe_cell(capsys: pytest.CaptureFixture[str]) -> None:
    assert vrobot(["check-cell", "pipe", "--quick"]) == 0
    rows = {
        line.split()[0]: " ".join(line.split()[1:])
        for line in capsys.readouterr().out.splitlines()
        if line.strip().startswith(("turn", "orbit", "carry"))
    }
    assert {"orbit+", "orbit-", "orbit+turning", "orbit-turning"} <= set(rows)
    for task in ("orbit+", "orbit-"):  # README: both fixed orbits whole with 4 handovers; neither arm alone
        assert rows[task].startswith("0.3 rad/s all, 4 handovers"), rows[task]
        assert rows[task].endswith("-")  # R2 cannot hold the start
    assert not rows["orbit-turning"].split("rad/s")[1].strip().startswith("all")


def test_check_cell_skips_the_oracle_when_the_initial_holder_cannot_reach(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def far(data: dict) -> None:  # type: ignore[type-arg]
        data["object"]["initial_pose"]["position"] = [0.0, 0.0, 3.0]

    assert vrobot(["check-cell", str(_cell_file(tmp_path, far)), "--quick"]) == 1
    captured = capsys.readouterr()
    assert "does not reach it" in captured.err
    assert "oracle skipped" in captured.out
    with pytest.raises(SystemExit):  # --quick and --no-oracle contradict each other: argparse's usage error
        vrobot(["check-cell", "inspection", "--quick", "--no-oracle"])


def test_check_cell_names_the_field_path_and_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    def bad(data: dict) -> None:  # type: ignore[type-arg]
        data["robots"][1]["base"]["position"][1] = "left"
        data["robots"][0]["home_q"] = [0.0, 0.0, 0.0]

    assert vrobot(["check-cell", str(_cell_file(tmp_path, bad))]) == 1
    err = capsys.readouterr().err
    assert "robots.1.base.position.1: Input should be a valid number" in err
    assert "robots.0.home_q" in err
    assert vrobot(["check-cell", str(tmp_path / "missing.yaml")]) == 2


def test_check_cell_refuses_an_initial_holder_that_cannot_reach(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def far(data: dict) -> None:  # type: ignore[type-arg]
        data["object"]["initial_pose"]["position"] = [0.0, 0.0, 3.0]

    assert vrobot(["check-cell", str(_cell_file(tmp_path, far))]) == 1
    assert "does not reach it" in capsys.readouterr().err


def test_indices_prints_the_five_indices_per_arm_and_grasp(capsys: pytest.CaptureFixture[str]) -> None:
    assert vrobot(["indices", "--cell", "inspection", "--position", "0", "0", "0.45"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines() if line.startswith(("R1", "R2"))]
    assert len(rows) == 12
    finite = [r for r in rows if r[3] != "-"]
    assert {(r[0], r[1]) for r in finite} == {("R1", "3"), ("R2", "2")}
    for r in finite:
        RJ, Phi, CR, Reval, Q = (float(x) for x in r[3:8])
        assert 0.0 < RJ <= 1.0
        assert 0.0 < Phi <= 1.0
        assert 0.0 <= CR <= 1.0
        assert Reval == pytest.approx(RJ * Phi * CR, abs=2e-4)  # Eq. (11), printed to 4 decimals
        assert Q > 0.0
    assert all(r[-1] == "unreachable" for r in rows if r[3] == "-")


def test_indices_refuses_a_zero_quaternion(capsys: pytest.CaptureFixture[str]) -> None:
    assert vrobot(["indices", "--orientation", "0", "0", "0", "0"]) == 1
    assert "orientation" in capsys.readouterr().err
