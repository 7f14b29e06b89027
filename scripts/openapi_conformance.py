"""schemathesis against the service's OpenAPI, with the operator token: every check, a bounded run.

Starts the real service (simulated cell, no viewer) on an ephemeral 127.0.0.1 port in this process, runs
``st run <url>/openapi.json --checks all`` against it (``Authorization: Bearer <token>``, one worker, a fixed
seed, ``--max-examples`` per operation; stopped after ``--max-time``), prints schemathesis's report and exits
with its status (0: no failure).
``PUT /api/obstacles/{name}`` gets a real obstacle name (else every case is a 404 and its body is never tested).

    python -m scripts.openapi_conformance [--cell inspection] [--max-examples 100] [--seed 1]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

TOKEN = "openapi-conformance-token"


def run_schemathesis(cell_name: str, *, max_examples: int, seed: int, max_time_s: float) -> tuple[int, str]:
    """(schemathesis's exit status, its report) against a fresh service on ``cell_name``."""
    from config.loader import load_cell
    from server.app import create_app
    from server.http_server import serve_in_thread

    cell = load_cell(cell_name)
    app = create_app(cell, token=TOKEN, viewer=False)
    obstacle = cell.obstacles[0].name if cell.obstacles else "none"
    st = Path(sys.executable).with_name("st")
    with tempfile.TemporaryDirectory() as tmp, serve_in_thread(app, timeout_s=60.0) as port:
        config = Path(tmp) / "schemathesis.toml"
        config.write_text(f'[parameters]\n"path.name" = "{obstacle}"\n', encoding="utf-8")
        cmd = [
            str(st),
            "--config-file",
            str(config),
            "run",
            f"http://127.0.0.1:{port}/openapi.json",
            "--checks",
            "all",
            "-H",
            f"Authorization: Bearer {TOKEN}",
            "--workers",
            "1",
            "--max-examples",
            str(max_examples),
            "--seed",
            str(seed),
            "--no-color",
        ]
        done = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            timeout=max_time_s,
            env={**os.environ, "NO_COLOR": "1"},
            cwd=tmp,  # its cache (.schemathesis/) stays out of the repository
        )
    return done.returncode, done.stdout + done.stderr


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cell", default="inspection")
    parser.add_argument("--max-examples", type=int, default=100, help="per operation and phase")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--max-time", type=float, default=600.0, help="the run is stopped after this [s]")
    args = parser.parse_args(argv)
    status, report = run_schemathesis(
        args.cell, max_examples=args.max_examples, seed=args.seed, max_time_s=args.max_time
    )
    print(report)
    return status


if __name__ == "__main__":
    sys.exit(main())
