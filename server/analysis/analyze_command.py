"""``vrobot analyze FILE…``: the paper's §V from recordings (see :mod:`server.analysis.spectral_analysis`).

vrobot analyze runs/vrobot-….mcap --json
vrobot analyze runs/*.mcap --plots docs/
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", help="session recordings (MCAP)")
    parser.add_argument("--json", action="store_true", help="print one JSON object per file")
    parser.add_argument(
        "--plots",
        metavar="DIR",
        default=None,
        help="write <name>_spectra.png and <name>_timeline.png there (needs the analysis extra: matplotlib)",
    )


def run(args: argparse.Namespace) -> int:
    from server.analysis.session_analysis import analyze
    from server.recording.recording_reader import RecordingError, read_recording

    rows = []
    for file in args.files:
        try:
            recording = read_recording(file)
            result = analyze(recording)
        except (RecordingError, ValueError, OSError) as e:
            print(f"vrobot analyze: {e}", file=sys.stderr)
            return 2
        out = {"file": file, **result.as_json()}
        if args.plots:
            from server.analysis.analysis_plots import plot_spectra, plot_timeline

            d = Path(args.plots)
            d.mkdir(parents=True, exist_ok=True)
            stem = Path(file).stem
            plot_spectra(result, d / f"{stem}_spectra.png", title=stem)
            plot_timeline(recording, d / f"{stem}_timeline.png", title=stem)
            out["plots"] = [str(d / f"{stem}_spectra.png"), str(d / f"{stem}_timeline.png")]
        rows.append(out)
        if args.json:
            print(json.dumps(out, sort_keys=True))
    if not args.json:
        print(
            "highest significant frequency [Hz] of the operator's linear / angular velocity (these set f_max),\n"
            "and of the object's and the joints' (reported); T_s from f_max"
        )
        print(
            f"{'file':34s} {'op lin':>7s} {'op ang':>7s} {'f_max':>7s} {'T_s [s]':>8s} "
            f"{'obj lin':>7s} {'obj ang':>7s} joints"
        )
        for r in rows:
            joints = ", ".join(f"{rid} {_hz(v)}" for rid, v in r["joints"].items())
            f_max = "-" if r["highest_frequency_hz"] is None else f"{r['highest_frequency_hz']:.3f}"
            print(
                f"{Path(r['file']).name:34s} {_hz(r['operator_linear']):>7s} {_hz(r['operator_angular']):>7s} "
                f"{f_max:>7s} {r['selection_period_s']!s:>8s} {_hz(r['object_linear']):>7s} "
                f"{_hz(r['object_angular']):>7s} {joints}"
            )
    return 0


def _hz(x: dict[str, float] | None) -> str:
    v = (x or {}).get("highest_frequency_hz")
    return "-" if v is None else f"{v:.3f}"
