"""Read a cell file (YAML) into a validated :class:`~config.schema.CellConfig`.

An invalid file raises :class:`CellConfigError` whose message lists every bad field as a dotted path with the
reason, e.g. ``robots.0.base.position: Tuple should have at most 3 items``; never a bare traceback.
"""

from __future__ import annotations

from pathlib import Path

import yaml
from pydantic import ValidationError

from config.schema import PACKAGE_DIR, CellConfig

BUILTIN_CELLS = ("inspection", "pipe")
"""Cells shipped in this package (``config/<name>.yaml``); ``inspection`` is the default."""
DEFAULT_CELL = "inspection"


class CellConfigError(ValueError):
    """A cell file that cannot be used; ``problems`` holds (field path, reason) pairs."""

    def __init__(self, source: str, problems: list[tuple[str, str]]) -> None:
        self.source = source
        self.problems = problems
        lines = "\n".join(f"  {path or '<root>'}: {reason}" for path, reason in problems)
        super().__init__(f"invalid cell configuration {source}:\n{lines}")


def resolve_cell_path(name_or_path: str | Path) -> Path:
    """A built-in cell name (``"pipe"``) or a path to a YAML file."""
    text = str(name_or_path)
    if text in BUILTIN_CELLS:
        return PACKAGE_DIR / f"{text}.yaml"
    return Path(text)


def load_cell(name_or_path: str | Path = DEFAULT_CELL) -> CellConfig:
    """Load and validate a cell; raise :class:`CellConfigError` with field paths on any problem."""
    path = resolve_cell_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise CellConfigError(str(path), [("", f"cannot read file: {e.strerror or e}")]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise CellConfigError(str(path), [("", f"not valid YAML: {e}")]) from None
    return parse_cell(data, source=str(path))


def parse_cell(data: object, *, source: str = "<data>") -> CellConfig:
    """Validate already-parsed data (a mapping) as a cell."""
    if not isinstance(data, dict):
        raise CellConfigError(source, [("", "the top level must be a mapping")])
    try:
        return CellConfig.model_validate(data)
    except ValidationError as e:
        problems = [(".".join(str(p) for p in err["loc"]), err["msg"]) for err in e.errors()]
        raise CellConfigError(source, problems) from None
