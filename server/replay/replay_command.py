"""``vrobot replay FILE``: re-drive a recorded session on simulated time (see :mod:`server.replay.replay_session`).

vrobot replay runs/vrobot-….mcap --json
vrobot replay runs/vrobot-….mcap --set method.selection.hysteresis_k=1.5 --compare
vrobot replay runs/vrobot-….mcap --record replay.mcap
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="a session recording (MCAP) written by vrobot serve or vrobot replay")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PARAM=VALUE",
        help="override a method parameter, e.g. method.selection.hysteresis_k=1.5 (repeatable)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON summary")
    parser.add_argument("--record", metavar="OUT", default=None, help="write the replay as a new MCAP file")
    parser.add_argument(
        "--compare", action="store_true", help="print the recorded run and the replay side by side"
    )
    parser.add_argument("--log-level", default="warning", choices=("debug", "info", "warning", "error"))


_ROWS = (
    ("duration_s", "duration [s]"),
    ("cycles", "selection cycles"),
    ("transfers", "transfers"),
    ("transfers_aborted", "transfers aborted"),
    ("late_transfer_holds", "holds by a late transfer"),
    ("time_held_s", "time held [s]"),
    ("min_clearance_m", "min clearance [m]"),
    ("min_arm_arm_m", "min arm-arm distance [m]"),
    ("min_av_selected", "min Av (selected)"),
)


def _cell(x: float | int | str | None) -> str:
    return "-" if x is None else (f"{x:.4g}" if isinstance(x, float) else str(x))


def comparison_table(recorded: dict[str, Any], replayed: dict[str, Any]) -> str:
    """The two summaries side by side, then the transfers' cycles."""
    lines = [f"{'':28s} {'recorded':>14s} {'replay':>14s}"]
    for key, label in _ROWS:
        lines.append(f"{label:28s} {_cell(recorded.get(key)):>14s} {_cell(replayed.get(key)):>14s}")
    for key in ("median", "p95", "max"):
        a, b = recorded["tracking_error_mm"][key], replayed["tracking_error_mm"][key]
        lines.append(f"{'tracking error ' + key + ' [mm]':28s} {_cell(a):>14s} {_cell(b):>14s}")
    for rid in sorted(set(recorded["time_active_s"]) | set(replayed["time_active_s"])):
        a, b = recorded["time_active_s"].get(rid), replayed["time_active_s"].get(rid)
        lines.append(f"{'time active ' + rid + ' [s]':28s} {_cell(a):>14s} {_cell(b):>14s}")
    a, b = recorded["operator_slowdown"]["slowed_share"], replayed["operator_slowdown"]["slowed_share"]
    lines.append(f"{'operator slowed (share)':28s} {_cell(a):>14s} {_cell(b):>14s}")
    lines.append("transfers (from→to: switch cycle):")
    ra = [t for t in recorded["transfer_list"]]
    rb = [t for t in replayed["transfer_list"]]
    for i in range(max(len(ra), len(rb))):
        fa = f"{ra[i]['from']}→{ra[i]['to']}: {_cell(ra[i]['switch_cycle'])}" if i < len(ra) else ""
        fb = f"{rb[i]['from']}→{rb[i]['to']}: {_cell(rb[i]['switch_cycle'])}" if i < len(rb) else ""
        lines.append(f"  {fa:>40s}   {fb:<40s}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from server.recording.recording_reader import RecordingError, read_recording
    from server.replay.replay_session import parse_overrides, replay
    from server.replay.session_summary import summarize

    logging.basicConfig(level=args.log_level.upper(), format="%(levelname)s %(name)s: %(message)s")
    try:
        recording = read_recording(args.file)
        overrides = parse_overrides(args.set)
        t0 = time.perf_counter()
        replayed = replay(recording, overrides=overrides, record_to=args.record)
        wall_s = time.perf_counter() - t0
    except (RecordingError, ValueError, OSError) as e:
        print(f"vrobot replay: {e}", file=sys.stderr)
        return 2
    summary = summarize(replayed)
    if args.json:
        print(json.dumps(summary, sort_keys=True))
    elif args.compare:
        print(comparison_table(summarize(recording), summary))
    else:
        print(
            f"{args.file}: {summary['duration_s']} s replayed in {wall_s:.1f} s: {summary['transfers']} transfers "
            f"at cycles {[t['switch_cycle'] for t in summary['transfer_list'] if t['completed']]}, "
            f"{summary['time_held_s']} s held, min clearance {summary['min_clearance_m']} m"
        )
    if args.compare and args.json:
        print(comparison_table(summarize(recording), summary), file=sys.stderr)
    if args.record:
        print(f"replay recorded into {args.record}", file=sys.stderr)
    return 0
