"""``vrobot feasibility CELL TASK``: the feasibility oracle's windows and limit for a task (issue 11, item 7).

Prints, per arm and grasp, the windows where the arm can hold the object on one continuous IK branch and, in
brackets, where it can grasp or release it there; then the handover's phases, the chain of handovers the
search found and how far it gets at ``--rate``, and the fastest rate at which the whole task is feasible.
``--png FILE`` draws the windows and the chain (matplotlib), ``--json`` prints everything as JSON instead.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from config.loader import CellConfigError, load_cell


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from robots.feasibility.task_path import TASK_NAMES

    parser.add_argument("cell", help="built-in cell name (inspection, pipe) or YAML path")
    parser.add_argument("task", help=f"one of: {', '.join(TASK_NAMES)}")
    parser.add_argument("--rate", type=float, default=0.25, help="operator rate [rad/s, or m/s for carry] (0.25)")
    parser.add_argument("--length-deg", type=float, default=None, help="total angle of a turn or orbit (720)")
    parser.add_argument(
        "--step", type=float, default=None, help="sample spacing [deg, or m for carry] (0.5°, 5 mm)"
    )
    parser.add_argument(
        "--jaw-angles", default=None, help="override the cell's object.jaw_angles_deg, e.g. 0,90 (comma-separated)"
    )
    parser.add_argument(
        "--jaw-faces",
        default=None,
        help="override object.jaw_angle_faces: +x,-x,... or all (the further angles' faces)",
    )
    parser.add_argument(
        "--retreat",
        choices=("coupled", "decoupled"),
        default="coupled",
        help="the outgoing arm's retreat follows the object (the handover code now) or not (coupled)",
    )
    parser.add_argument("--no-max-rate", action="store_true", help="skip the search for the fastest full rate")
    parser.add_argument("--png", default=None, help="also draw the windows and the chain into this PNG file")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    from robots.errors import VirtualRobotError
    from robots.feasibility import HandoverTiming, max_feasible_rate, named_task
    from robots.feasibility.feasibility_report import report_at, sample_task

    try:
        cell = load_cell(args.cell)
        if args.jaw_faces is not None:
            faces = None if args.jaw_faces == "all" else tuple(args.jaw_faces.split(","))
            cell.object.jaw_angle_faces = faces  # validated by pydantic on assignment
        if args.jaw_angles is not None:
            cell.object.jaw_angles_deg = tuple(float(a) for a in args.jaw_angles.split(","))
        task = named_task(
            cell, args.task, length=None if args.length_deg is None else math.radians(args.length_deg)
        )
        if not (math.isfinite(args.rate) and args.rate > 0.0):
            raise ValueError(f"--rate must be positive, got {args.rate}")
        step = None
        if args.step is not None:
            step = math.radians(args.step) if task.progress_unit == "rad" else args.step
        geometry = sample_task(cell, task, step=step)
        timing = HandoverTiming.from_cell(cell, retreat_coupled=args.retreat == "coupled")
        report = report_at(geometry, args.rate, timing)
        fastest = None if args.no_max_rate else max_feasible_rate(geometry, timing=timing)
    except (CellConfigError, VirtualRobotError, ValueError) as e:
        print(f"vrobot feasibility: {e}", file=sys.stderr)
        return 2
    if args.png:
        from server.feasibility_plot import plot_report

        plot_report(report, args.png)
    data = report_dict(report, fastest, args.no_max_rate)
    if args.json:
        print(json.dumps(data, indent=1))
    else:
        print(report_text(data))
    return 0


def _fmt(x: float, unit: str) -> str:
    return f"{math.degrees(x):.1f}°" if unit == "rad" else f"{x:.3f} m"


def report_dict(report: Any, fastest: float | None, skipped: bool) -> dict[str, Any]:
    """The report as plain data (progress in degrees for turns and orbits, metres for paths)."""
    from robots.feasibility.branch_tracks import dominant_tracks
    from robots.feasibility.chain_search import handover_samples
    from robots.kinematics.cube_grasps import grasp_name

    g = report.geometry
    cell = g.cell
    unit = g.task.progress_unit
    conv = math.degrees if unit == "rad" else float
    s = g.progress
    windows: dict[str, list[dict[str, Any]]] = {}
    for tr in dominant_tracks(report.tracks):  # a window another branch's covers is left out
        windows.setdefault(f"{tr.robot_id} {grasp_name(cell.object, tr.grasp)}", []).append(
            {
                "hold": [conv(s[tr.start]), conv(s[tr.stop])],
                "grasp_release": [[conv(s[a]), conv(s[b])] for a, b in tr.grasp_runs()],
                "ends": tr.end_reason,
            }
        )
    chain = []
    for link in report.chain.links:
        tr = report.tracks[link.track]
        chain.append(
            {
                "robot": tr.robot_id,
                "grasp": grasp_name(cell.object, tr.grasp),
                "handover_start": None if link.handover_start is None else conv(s[link.handover_start]),
                "holds_from": conv(s[link.entry]) if link.entry < s.size else None,
                "window_end": conv(s[tr.stop]),
                "ends": tr.end_reason,
            }
        )
    t = report.timing
    return {
        "cell": cell.name,
        "task": g.task.name,
        "unit": "deg" if unit == "rad" else "m",
        "length": conv(g.task.length),
        "rate": report.rate,
        "rate_unit": f"{unit}/s",
        "step": conv(g.step),
        "arms": list(g.arms),
        "grasps": len(g.face_of_grasp),
        "handover_s": {
            "approach": t.approach_s,
            "grasp": t.grasp_s,
            "both_hold": t.both_hold_s,
            "release": t.release_s,
            "retreat": t.retreat_s,
            "retreat_coupled": t.retreat_coupled,
            "total": t.total_s,
            "samples": list(handover_samples(t, rate=report.rate, step=g.step)),
        },
        "windows": windows,
        "chain": chain,
        "limit": conv(report.limit) if report.chain.reach >= 0 else None,
        "complete": report.chain.complete,
        "handovers": max(len(chain) - 1, 0),
        "max_full_rate": None if skipped else fastest,
        "max_rate_searched": not skipped,
    }


def report_text(d: dict[str, Any]) -> str:
    """The report as the text table ``vrobot feasibility`` prints."""
    u = "°" if d["unit"] == "deg" else " m"
    h = d["handover_s"]

    def r(a: float, b: float) -> str:
        return f"{a:.1f}–{b:.1f}{u}" if u == "°" else f"{a:.3f}–{b:.3f}{u}"

    lines = [
        f"{d['cell']} {d['task']}: {d['length']:.1f}{u} at {d['rate']:g} {d['rate_unit']}, "
        f"{len(d['arms'])} arms × {d['grasps']} grasps, a sample every {d['step']:.3g}{u}",
        f"handover {h['total']:.2f} s = approach {h['approach']:.2f} + grasp {h['grasp']:.2f} + both hold "
        f"{h['both_hold']:.3f} + release {h['release']:.2f} + retreat {h['retreat']:.2f} "
        f"({'coupled to the object' if h['retreat_coupled'] else 'decoupled'}); samples in/both/out/next "
        f"{'/'.join(str(x) for x in h['samples'])}",
        "",
        "hold windows on one IK branch [grasp/release windows inside] (why the window ends):",
    ]
    for name, ws in d["windows"].items():
        parts = []
        for w in ws:
            inner = ", ".join(r(a, b) for a, b in w["grasp_release"]) or "none"
            parts.append(f"{r(*w['hold'])} [{inner}]" + (f" ({w['ends']})" if w["ends"] else ""))
        lines.append(f"  {name:10s} " + "; ".join(parts))
    lines.append("")
    lines.append("chain:")
    for c in d["chain"]:
        start = "start" if c["handover_start"] is None else f"handover from {c['handover_start']:.1f}{u}"
        lines.append(
            f"  {c['robot']} {c['grasp']:8s} {start}, holds until {c['window_end']:.1f}{u}"
            + (f" ({c['ends']})" if c["ends"] else "")
        )
    lim = "none (the initial holder cannot hold at the start)" if d["limit"] is None else f"{d['limit']:.1f}{u}"
    lines.append(
        f"limit at {d['rate']:g} {d['rate_unit']}: {lim}"
        + (" = the whole task" if d["complete"] else "")
        + f", {d['handovers']} handovers"
    )
    if d["max_full_rate"] is not None:
        lines.append(f"whole task feasible up to {d['max_full_rate']:.3f} {d['rate_unit']}")
    elif d["max_rate_searched"]:
        lines.append("whole task: not feasible at any rate ≥ 0.01")
    return "\n".join(lines)
