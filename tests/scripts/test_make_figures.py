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


def test_fig6_line_is_followed_on_one_branch_to_the_edge_of_the_workspace() -> None:
    """The figure's configurations move continuously (no joint steps more than 0.6 rad between poses 6 mm
    apart, where the old nearest-branch IK flipped the elbow at y ≈ 0.195: J3 0.42 → −0.31, J4 −1.4 → 0.25)
    and reach the last pose any branch reaches."""
    import numpy as np

    from robots.geometry.se3 import pose_matrix

    m = _module()
    arm, T_to, p0, home, _g = m._inspection_arm()
    ys = np.linspace(-0.10, 0.26, 60)
    T = pose_matrix(p0 + np.outer(ys, [0.0, 1.0, 0.0]), np.tile([1.0, 0.0, 0.0, 0.0], (ys.size, 1)))
    Q = m._follow(arm, T, T_to, home, farthest=True)
    ok = ~np.isnan(Q).any(axis=1)
    reachable = arm.ik_all(T, np.broadcast_to(T_to, (ys.size, 4, 4))).valid.any(axis=1)
    assert ok.sum() == reachable.sum()
    assert np.abs(np.diff(Q[ok], axis=0)).max() < 0.6
    np.testing.assert_allclose(arm.object_poses(Q[ok], T_to), T[ok], atol=1e-9)
