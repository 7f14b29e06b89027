"""scripts/make_figures.py writes its figures (a PNG a reader can open) without a display."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "make_figures.py"


def test_fig4_is_written_as_a_png(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("make_figures", SCRIPT)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = module.fig4_joint_limit_index(tmp_path / "fig4.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 10_000  # four curves, axes and a legend, not an empty canvas


def _module() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_figures", SCRIPT)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_fig5_joint_limits_along_a_polynomial_trajectory_is_written(tmp_path: Path) -> None:
    data = _module().fig5_joint_limits_along_trajectory(tmp_path / "fig5.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 30_000  # three panels of six joints' curves


def test_fig6_manipulability_ellipsoids_are_written(tmp_path: Path) -> None:
    data = _module().fig6_manipulability_ellipsoid(tmp_path / "fig6.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 30_000  # 3-D ellipsoids and the singular values
