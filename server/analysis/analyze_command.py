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
            f"{'file':40s} {'f_lin [Hz]':>10s} {'f_ang [Hz]':>10s} {'f_max [Hz]':>10s} {'T_s [s]':>8s} joints [Hz]"
        )
        for r in rows:
            lin = (r["object_linear"] or {}).get("highest_frequency_hz")
            ang = (r["object_angular"] or {}).get("highest_frequency_hz")
            joints = ", ".join(f"{rid} {v['highest_frequency_hz']}" for rid, v in r["joints"].items())
            print(
                f"{Path(r['file']).name:40s} {lin!s:>10s} {ang!s:>10s} {r['highest_frequency_hz']!s:>10s} "
                f"{r['selection_period_s']!s:>8s} {joints}"
            )
    return 0
