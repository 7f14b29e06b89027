"""End-to-end tracking of the pipe demo: the object vs. the operator's target, on ``sim`` and on ``val3``.

Runs the real service (uvicorn on loopback, selection worker process) with the built-in ``pipe`` demo as the
operator, once with the simulated arms and once with both arms on the val3 backend against two controller
emulators on loopback (their own process). An observer WebSocket client records every ``state`` message
(one per T_s). Per run: the object's position error [mm] and orientation error [deg] against the target,
median / p95 / max over the cycles the state does NOT say held; how many cycles that is; the transfers (the
active arm changed); the demo's duration [s]; the host's load average.

    python -m benchmarks.bench_tracking [--cell pipe] [--demo pipe] [--backends sim val3] [--timeout 90]
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import logging
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from typing import Any

import numpy as np
import websockets

from config.loader import load_cell
from config.schema import CellConfig
from robots.geometry.se3 import quat_to_matrix
from server.app import create_app
from server.backends.val3.emulated_cell import EmulatedControllers
from server.http_server import serve_in_thread

TOKEN = "bench-token"


@dataclass(frozen=True)
class TrackingResult:
    backend: str
    cycles: int
    """State messages recorded."""
    followed: int
    """Of which not held."""
    position_mm: tuple[float, float, float]
    """Median, p95, max of |p_object − p_target| over the followed cycles [mm]."""
    orientation_deg: tuple[float, float, float]
    """Median, p95, max of the rotation angle between object and target over the followed cycles [deg]."""
    transfers: int
    duration_s: float
    load: tuple[float, float, float]


@contextmanager
def _serve(cell: CellConfig, demo: str) -> Iterator[tuple[str, Any]]:
    app = create_app(cell, token=TOKEN, demo=demo, viewer=False)
    with serve_in_thread(app) as port:
        yield f"127.0.0.1:{port}", app.state.service


async def _record(url: str, service: Any, timeout_s: float) -> list[dict[str, Any]]:
    states: list[dict[str, Any]] = []
    async with websockets.connect(f"ws://{url}/ws/teleop") as ws:
        await ws.send(json.dumps({"type": "hello", "role": "observer"}))
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 5.0))
            if msg["type"] != "state":
                continue
            states.append(msg)
            if service.operator is None and len(states) > 10:  # the demo player let go: it ended
                break
    return states


def _errors(states: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """Position [mm] and orientation [deg] errors (n,) of the given states."""
    p_obj = np.array([s["object"]["position"] for s in states]).reshape(-1, 3)
    p_tgt = np.array([s["target"]["position"] for s in states]).reshape(-1, 3)
    dp = 1000.0 * np.linalg.norm(p_obj - p_tgt, axis=1)
    angles = []
    for s in states:
        # angle of R_object^T R_target: acos((trace − 1) / 2)
        R = quat_to_matrix(s["object"]["orientation"]).T @ quat_to_matrix(s["target"]["orientation"])
        angles.append(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))
    return dp, np.asarray(angles)


def _stats(x: np.ndarray) -> tuple[float, float, float]:
    if x.size == 0:
        return (float("nan"), float("nan"), float("nan"))
    return float(np.median(x)), float(np.percentile(x, 95)), float(np.max(x))


def run_once(base: CellConfig, backend: str, demo: str, timeout_s: float) -> TrackingResult:
    emulators = EmulatedControllers(base) if backend == "val3" else None
    with emulators if emulators is not None else nullcontext():
        cell = emulators.cell() if emulators is not None else base
        with _serve(cell, demo) as (url, service):
            t0 = time.monotonic()
            states = asyncio.run(_record(url, service, timeout_s))
            duration = time.monotonic() - t0
    followed = [s for s in states if not s["held"]]
    dp, dr = _errors(followed)
    transfers = sum(1 for a, b in itertools.pairwise(states) if a["active"] != b["active"])
    return TrackingResult(
        backend, len(states), len(followed), _stats(dp), _stats(dr), transfers, duration, os.getloadavg()
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cell", default="pipe")
    parser.add_argument("--demo", default="pipe")
    parser.add_argument("--backends", nargs="+", default=["sim", "val3"], choices=["sim", "val3"])
    parser.add_argument("--timeout", type=float, default=90.0, help="longest run [s]")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    base = load_cell(args.cell)
    results = [run_once(base, b, args.demo, args.timeout) for b in args.backends]
    print(f"{args.demo} demo on cell {args.cell}: object vs. operator target over the cycles not held")
    print(
        f"{'backend':8} {'cycles':>6} {'followed':>8} {'pos med':>8} {'p95':>7} {'max':>7} [mm]"
        f" {'rot med':>8} {'p95':>7} {'max':>7} [deg] {'transfers':>9} {'duration':>9} load"
    )
    for r in results:
        pm, rm = r.position_mm, r.orientation_deg
        print(
            f"{r.backend:8} {r.cycles:6d} {r.followed:8d} {pm[0]:8.2f} {pm[1]:7.2f} {pm[2]:7.2f}     "
            f" {rm[0]:8.3f} {rm[1]:7.3f} {rm[2]:7.3f}      {r.transfers:9d} {r.duration_s:8.1f}s"
            f" {r.load[0]:.2f}"
        )


if __name__ == "__main__":
    main()
