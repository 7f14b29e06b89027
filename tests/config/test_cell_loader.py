"""Cell files: the shipped cells load; a bad file names the field and the reason, never a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from config.loader import BUILTIN_CELLS, CellConfigError, load_cell


@pytest.mark.parametrize("name", BUILTIN_CELLS)
def test_builtin_cells_load(name: str) -> None:
    cell = load_cell(name)
    assert cell.name == name
    assert len(cell.robots) == 2
    assert cell.method.timing.selection_period_s == pytest.approx(0.144)
    assert cell.method.timing.comm_period_s == pytest.approx(0.018)
    assert cell.server.host == "127.0.0.1"


def test_inspection_cell_has_a_camera_and_pipe_cell_a_pipe() -> None:
    assert load_cell("inspection").camera is not None
    assert "pipe" in [o.name for o in load_cell("pipe").obstacles]


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "cell.yaml"
    p.write_text(text, encoding="utf-8")
    return p


def test_bad_field_is_reported_with_its_path(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        "name: x\nrobots:\n  - id: R1\n    base: {position: [0, 0]}\n",
    )
    with pytest.raises(CellConfigError) as info:
        load_cell(path)
    assert ("robots.0.base.position.2", "Field required") in info.value.problems
    assert "robots.0.base.position.2: Field required" in str(info.value)


def test_unknown_field_is_an_error(tmp_path: Path) -> None:
    path = _write(tmp_path, "name: x\nrobots:\n  - id: R1\n    colour: red\n")
    with pytest.raises(CellConfigError) as info:
        load_cell(path)
    assert ("robots.0.colour", "Extra inputs are not permitted") in info.value.problems


def test_inconsistent_cell_is_refused(tmp_path: Path) -> None:
    path = _write(tmp_path, "name: x\nrobots:\n  - id: R1\n  - id: R1\n")
    with pytest.raises(CellConfigError, match="unique"):
        load_cell(path)


def test_invalid_yaml_and_missing_file_are_clear(tmp_path: Path) -> None:
    with pytest.raises(CellConfigError, match="not valid YAML"):
        load_cell(_write(tmp_path, "name: [unclosed\n"))
    with pytest.raises(CellConfigError, match="cannot read file"):
        load_cell(tmp_path / "missing.yaml")


def test_selection_parameters_are_validated(tmp_path: Path) -> None:
    text = "name: x\nrobots: [{id: R1}]\nmethod:\n  selection: {accel_low: 3.0, accel_high: 1.0}\n"
    with pytest.raises(CellConfigError, match="accel_low"):
        load_cell(_write(tmp_path, text))
