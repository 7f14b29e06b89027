"""``vrobot tune FILE…``: tune the hysteresis k and Eq. (12)'s A/B map over recorded sessions
(:mod:`server.tuning.hysteresis_tuning`).

    vrobot tune runs/a.mcap runs/b.mcap runs/c.mcap --trials 12 --workers 2
    vrobot tune runs/*.mcap --storage postgresql://host/db --study cell-a   # on each of several hosts
    vrobot tune runs/*.mcap --write tuned.yaml
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import optuna


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", help="session recordings (MCAP) to replay for each candidate")
    parser.add_argument("--trials", type=int, default=12, help="finished trials the study needs (all workers)")
    parser.add_argument(
        "--workers", type=int, default=1, help="local worker processes (each trial one replay of every session)"
    )
    parser.add_argument(
        "--storage",
        default=None,
        help="optuna RDB storage URL shared by every worker and host (default: a SQLite file in a temp dir)",
    )
    parser.add_argument("--study", default="vrobot-tune", help="optuna study name (shared by all its workers)")
    parser.add_argument("--seed", type=int, default=0, help="the TPE sampler's seed")
    parser.add_argument(
        "--write", metavar="CELL.yaml", default=None, help="write the recorded cell with the chosen values"
    )
    parser.add_argument("--json", action="store_true", help="print the table and the choice as JSON")


def _table(trials: list[optuna.trial.FrozenTrial], n_sessions: int) -> str:
    head = (
        f"{'trial':>5s} {'k':>6s} {'a_max':>6s} {'a_min':>6s} "
        + " ".join(f"{'s' + str(i + 1) + ' tr/ab/late/held/clear':>30s}" for i in range(n_sessions))
        + f" {'cost':>8s}"
    )
    lines = [head]
    for t in trials:
        sessions = t.user_attrs.get("sessions", [])
        cells = " ".join(
            f"{s['transfers']:>6d}/{s['aborted']}/{s['late_holds']}/{s['time_held_s']:.1f}/"
            f"{(s['min_clearance_m'] or 0) * 1000:.0f}mm".rjust(30)
            for s in sessions
        )
        lines.append(
            f"{t.number:>5d} {t.params['hysteresis_k']:>6.3f} {t.params['a_max']:>6.3f} "
            f"{t.user_attrs.get('a_min', float('nan')):>6.3f} {cells} {t.value:>8.2f}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import optuna
    import yaml

    from server.recording.recording_reader import RecordingError, read_recording
    from server.tuning.hysteresis_tuning import Candidate, create_study, run_worker

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        first = read_recording(args.files[0])
        for f in args.files[1:]:
            read_recording(f, topics={"event/session"}).session  # noqa: B018 - validates each file up front
        cell = first.session["cell"]
    except (RecordingError, OSError) as e:
        print(f"vrobot tune: {e}", file=sys.stderr)
        return 2
    sel = cell["method"]["selection"]
    baseline = Candidate(float(sel["hysteresis_k"]), float(sel["a_max"]), float(sel["a_min"]))
    with tempfile.TemporaryDirectory(prefix="vrobot-tune-") as tmp:
        storage = args.storage or f"sqlite:///{Path(tmp) / 'tune.db'}"
        create_study(storage, args.study, seed=args.seed, baseline=baseline)
        t0 = time.perf_counter()
        if args.workers <= 1:
            run_worker(args.files, storage, args.study, args.trials)
        else:
            # the cell's own values (the enqueued first trial) run here first: workers popping one enqueued
            # trial together would both run it (optuna's SQLite storage has no row lock; optuna#4621)
            run_worker(args.files, storage, args.study, 1)
            ctx = multiprocessing.get_context("spawn")
            procs = [
                ctx.Process(target=run_worker, args=(args.files, storage, args.study, args.trials))
                for _ in range(args.workers)
            ]
            for p in procs:
                p.start()
            for p in procs:
                p.join()
            if any(p.exitcode != 0 for p in procs):
                print("vrobot tune: a worker failed", file=sys.stderr)
                return 1
        wall_s = time.perf_counter() - t0
        study = optuna.load_study(study_name=args.study, storage=storage)
        done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
        best = study.best_trial
    chosen = {
        "hysteresis_k": round(best.params["hysteresis_k"], 4),
        "a_max": round(best.params["a_max"], 4),
        "a_min": best.user_attrs["a_min"],
    }
    if args.json:
        print(
            json.dumps(
                {
                    "trials": [
                        {
                            "number": t.number,
                            "params": t.params,
                            "a_min": t.user_attrs.get("a_min"),
                            "cost": t.value,
                            "sessions": t.user_attrs.get("sessions"),
                        }
                        for t in done
                    ],
                    "chosen": chosen,
                    "cost": best.value,
                    "wall_s": round(wall_s, 1),
                    "workers": args.workers,
                }
            )
        )
    else:
        print(_table(sorted(done, key=lambda t: t.number), len(args.files)))
        print(
            f"chosen (trial {best.number}, cost {best.value:.2f}): "
            + ", ".join(f"{k}={v}" for k, v in chosen.items())
        )
        print(
            f"{len(done)} trials over {len(args.files)} sessions in {wall_s:.1f} s with {args.workers} worker(s)"
        )
    if args.write:
        new_cell = json.loads(json.dumps(cell))
        new_cell["method"]["selection"].update(chosen)
        Path(args.write).write_text(
            "# written by vrobot tune from "
            + ", ".join(args.files)
            + "\n"
            + yaml.safe_dump(new_cell, sort_keys=False)
        )
        print(f"wrote {args.write}", file=sys.stderr)
    return 0
