"""The feasibility oracle's windows and chain as a PNG (matplotlib, imported only here)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from robots.feasibility import FeasibilityReport


def plot_report(report: FeasibilityReport, path: str) -> None:
    """One row per arm and grasp: its hold windows (light), grasp/release windows (dark), the chain's holds
    (outlined, red) and the limit (a vertical line). Raises RuntimeError when matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # a dev dependency (pyproject's dev extra)
        raise RuntimeError("--png needs matplotlib (pip install matplotlib)") from e
    from robots.feasibility.branch_tracks import dominant_tracks
    from robots.kinematics.cube_grasps import grasp_name

    g = report.geometry
    cell = g.cell
    rad = g.task.progress_unit == "rad"
    conv = math.degrees if rad else float
    s = g.progress
    rows = [(rid, k) for rid in g.arms for k in range(len(g.face_of_grasp))]
    row_of = {key: i for i, key in enumerate(rows)}
    fig, ax = plt.subplots(figsize=(11, 0.28 * len(rows) + 1.6))
    half = 0.5 * g.step
    for tr in dominant_tracks(report.tracks):
        y = row_of[(tr.robot_id, tr.grasp)]
        a, b = conv(s[tr.start] - half), conv(s[tr.stop] + half)
        ax.barh(y, b - a, left=a, height=0.7, color="#b9d3ee", edgecolor="none")
        for ga, gb in tr.grasp_runs():
            ax.barh(y, conv(s[gb] - s[ga] + g.step), left=conv(s[ga] - half), height=0.35, color="#1f4e79")
    links = report.chain.links
    for i, link in enumerate(links):
        tr = report.tracks[link.track]
        y = row_of[(tr.robot_id, tr.grasp)]
        start = link.handover_start if link.handover_start is not None else 0
        end = min(tr.stop, links[i + 1].handover_start if i + 1 < len(links) else tr.stop)  # type: ignore[type-var]
        ax.barh(y, conv(s[end] - s[start]), left=conv(s[start]), height=0.8, fill=False, edgecolor="red", lw=1.5)
    if report.chain.reach >= 0:
        ax.axvline(conv(report.limit), color="red", ls="--", lw=1)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"{rid} {grasp_name(cell.object, k)}" for rid, k in rows], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0, conv(g.task.length))
    ax.set_xlabel(f"{g.task.name} progress [{'deg' if rad else 'm'}]")
    unit = "rad/s" if rad else "m/s"
    lim = f"{conv(report.limit):.1f}{'°' if rad else ' m'}" if report.chain.reach >= 0 else "none"
    ax.set_title(
        f"{cell.name} {g.task.name} at {report.rate:g} {unit}: hold (light), grasp/release (dark), chain (red); "
        f"limit {lim}, {max(len(links) - 1, 0)} handovers",
        fontsize=9,
    )
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
