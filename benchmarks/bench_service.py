"""Service timing: operator message → joint command latency, 18 ms command-stream jitter, missed deadlines.

Runs the real app (uvicorn, loopback, ephemeral port) on a cell with 20 observer clients and one operator
streaming twists at 50 Hz, for ``--seconds``. At the same time a bare 18 ms asyncio timer with no work runs in
its own process: its lateness is the host's floor for the jitter (what no service design can go below
here). Goals (issue #4): latency p99 ≤ 20 ms, jitter p99 ≤ 2 ms,
0 missed selection deadlines.

    python -m benchmarks.bench_service [--cell inspection] [--seconds 10] [--observers 20] [--selection both]
                                       [--recording both] [--rest-clients 0]

``--rest-clients N`` adds N REST clients polling ``/api/state`` and ``/api/health`` at 10 Hz each (issue 13's
load: ``--seconds 60 --observers 50 --rest-clients 20 --selection process``).

``--selection process`` (the default service) runs the evaluator in its worker process, ``thread`` in a
thread of the service process (the GIL comparison), ``both`` runs the two one after the other.
``--recording off|on|both``: the service with ``--no-record`` and/or recording its session (MCAP, issue 12)
into a temporary directory, one after the other in the same run; with recording on, the recorder's
messages, dropped messages and bytes per minute are printed, and with ``both`` a last line compares the
jitter and latency p99 of the two (goal: within 10 % or 0.2 ms of each other). The load
average of the host is printed with each run: the machine is shared, numbers are only comparable at a
similar load.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import socket
import subprocess
import sys
import tempfile
import time
from multiprocessing.connection import Connection
from typing import Any

import httpx
import numpy as np
import websockets

TOKEN = "bench-token"


async def _clients(
    url: str, seconds: float, observers: int, rest_clients: int = 0, holds: dict[str, Any] | None = None
) -> tuple[int, int, int]:
    """Run the clients; ``holds`` (filled in): the operator's count of ``states`` and ``held`` ones, and
    ``first`` = (when [s after the clients started], reason) of the first held state."""
    holds = {} if holds is None else holds
    holds.update(states=0, held=0, first=None)

    async def observer() -> int:
        n = 0
        async with websockets.connect(url, ping_interval=None) as ws:
            await ws.send(json.dumps({"type": "hello", "role": "observer"}))
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                try:
                    await asyncio.wait_for(ws.recv(), 0.5)
                    n += 1
                except TimeoutError:
                    pass
        return n

    async def operator() -> int:
        async with websockets.connect(url, ping_interval=None) as ws:
            await ws.send(json.dumps({"type": "hello", "role": "operator", "token": TOKEN}))
            await ws.recv()
            await ws.send(json.dumps({"type": "resume"}))

            async def drain() -> None:
                # read the states: a client that never reads stops answering the server's keepalive pings
                # (its receive queue fills), and uvicorn closes the connection after 20 + 20 s
                async for text in ws:
                    m = json.loads(text)
                    if m.get("type") == "state":
                        holds["states"] += 1
                        if m.get("held"):
                            holds["held"] += 1
                            if holds["first"] is None:
                                holds["first"] = (time.monotonic() - t_start, str(m.get("reason")))

            reader = asyncio.create_task(drain())
            end = time.monotonic() + seconds
            k = 0
            while time.monotonic() < end:
                w = 0.3 * np.sin(0.5 * k * 0.02)
                await ws.send(json.dumps({"type": "twist", "linear": [0, 0, 0], "angular": [0, 0, w]}))
                k += 1
                await asyncio.sleep(0.02)
            reader.cancel()
        return k

    base = url.replace("ws://", "http://").removesuffix("/ws/teleop")

    async def rest_client(i: int) -> tuple[int, int]:
        ok = failed = 0
        async with httpx.AsyncClient(base_url=base, timeout=2.0) as client:
            next_s = time.monotonic() + 0.1 * i / max(1, rest_clients)  # spread over the 100 ms period
            end = time.monotonic() + seconds
            k = 0
            while time.monotonic() < end:
                await asyncio.sleep(max(0.0, next_s - time.monotonic()))
                try:
                    r = await client.get("/api/state" if k % 2 == 0 else "/api/health")
                    ok, failed = (ok + 1, failed) if r.status_code == 200 else (ok, failed + 1)
                except httpx.HTTPError:
                    failed += 1
                k += 1
                next_s += 0.1
        return ok, failed

    t_start = time.monotonic()
    results = await asyncio.gather(
        *(observer() for _ in range(observers)), *(rest_client(i) for i in range(rest_clients)), operator()
    )
    states = int(sum(results[:observers]))  # type: ignore[arg-type]
    rest = results[observers : observers + rest_clients]
    return states, sum(r[0] for r in rest), sum(r[1] for r in rest)  # type: ignore[index]


def _timer_probe(seconds: float, period_s: float, out: Connection) -> None:
    """The host's floor: a bare asyncio loop in its own process ticking the service's command timer (a
    DeadlineTimer with the precise tail) every ``period_s`` with no work at all; sends its lateness samples [s]
    and the deadlines it missed (a wake-up more than a period late: the host's own missed deadlines)."""
    from server.runtime.deadline_timer import PRECISE_TAIL_S, DeadlineTimer

    async def run() -> tuple[list[float], int]:
        timer = DeadlineTimer(period_s, history=int(seconds / period_s) + 16, precise_tail_s=PRECISE_TAIL_S)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            await timer.wait()
        return list(timer.lateness_s), timer.missed

    out.send(asyncio.run(run()))


def run_once(args: argparse.Namespace, selection: str, recording: bool) -> dict[str, Any]:
    # the service runs in its own process, as deployed, so the clients' Python does not share its GIL
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cmd = [sys.executable, "-m", "server.serve_command", "--cell", args.cell, "--port", str(port)]
    if selection == "thread":
        cmd.append("--selection-in-thread")
    record_dir = tempfile.TemporaryDirectory(prefix="bench-service-rec-")
    cmd += ["--record-dir", record_dir.name] if recording else ["--no-record"]
    proc = subprocess.Popen([*cmd, "--no-viewer", "--token", TOKEN, "--log-level", "error"])
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 30.0
        while True:
            try:
                httpx.get(f"{base}/api/health", timeout=1.0)
                break
            except httpx.HTTPError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError("service did not start") from None
                time.sleep(0.1)
        before = httpx.get(f"{base}/api/health").json()
        probe_rx, probe_tx = multiprocessing.Pipe(duplex=False)
        probe = multiprocessing.get_context("spawn").Process(
            target=_timer_probe, args=(args.seconds, 0.018, probe_tx), daemon=True
        )
        probe.start()
        holds: dict[str, Any] = {}
        states, rest_ok, rest_failed = asyncio.run(
            _clients(f"ws://127.0.0.1:{port}/ws/teleop", args.seconds, args.observers, args.rest_clients, holds)
        )
        h = httpx.get(f"{base}/api/health").json()
        probe_lateness, probe_missed = probe_rx.recv() if probe_rx.poll(10.0) else ([], None)
        probe.join(5.0)
    finally:
        proc.terminate()
        proc.wait(10.0)
        record_dir.cleanup()

    def ms(x: float | None) -> str:
        return "     n/a" if x is None else f"{x:8.2f}"

    load = os.getloadavg()
    print(
        f"cell {args.cell}, {args.seconds:.0f} s, {args.observers} observers, {args.rest_clients} REST clients "
        f"at 10 Hz, selection in a {selection}, recording {'on' if recording else 'off'}; "
        f"core: {h['core']}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores"
    )

    def row(name: str, pct: dict[str, float] | None, goal: str) -> str:
        p = pct or {}
        return f"{name:46s} {ms(p.get('p50'))} {ms(p.get('p90'))} {ms(p.get('p99'))}  {goal}"

    print(f"{'metric':46s} {'median':>8s} {'p90':>8s} {'p99':>8s}  goal (p99)")
    print(row("operator msg -> joint command latency [ms]", h["latency_ms"], "<= 20"))
    print(row("18 ms command tick lateness (jitter) [ms]", h["command_jitter_ms"], "<= 2"))
    floor = None
    if probe_lateness:
        p50, p90, p99 = np.percentile(probe_lateness, [50, 90, 99]) * 1000.0
        floor = {"p50": float(p50), "p90": float(p90), "p99": float(p99)}
    print(row("  host floor: idle 18 ms timer, own process [ms]", floor, "(same time, no work)"))
    print(row("selection compute: evaluate + plan + IPC [ms]", h["selection_compute_ms"], "< 144"))
    print(f"missed selection deadlines: {h['selection_missed'] - before['selection_missed']}  (goal 0)")
    print(
        f"missed command deadlines:   {h['command_missed'] - before['command_missed']}  (goal 0; the idle "
        f"timer, own process, same time: {'n/a' if probe_missed is None else probe_missed})"
    )
    print(f"selection cycles: {h['cycle']}, command ticks: {h['command_ticks']}, held: {h['held']}", h["reason"])
    print(f"state messages received by observers: {states}")
    first = holds["first"]
    print(
        f"held states seen by the operator: {holds['held']} of {holds['states']}"
        + ("" if first is None else f", the first {first[0]:.1f} s after the clients started: {first[1]}")
    )
    rec = h.get("recording") or {}
    if recording:
        elapsed_min = (h["command_ticks"] * 0.018) / 60.0
        print(
            f"recording: {rec.get('messages')} messages, {rec.get('dropped')} dropped, {rec.get('bytes')} bytes "
            f"({rec.get('bytes', 0) / max(elapsed_min, 1e-9) / 1e6:.2f} MB per minute), error: {rec.get('error')}"
        )
    if args.rest_clients:
        print(f"REST requests: {rest_ok} answered 200, {rest_failed} failed")
    return {"health": h, "floor": floor}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cell", default="inspection")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--observers", type=int, default=20)
    parser.add_argument("--selection", choices=("process", "thread", "both"), default="both")
    parser.add_argument("--recording", choices=("off", "on", "both"), default="both")
    parser.add_argument(
        "--repeat", type=int, default=1, help="pairs of runs (off, on alternating: the host's load drifts)"
    )
    parser.add_argument("--rest-clients", type=int, default=0, help="REST clients polling at 10 Hz each")
    args = parser.parse_args()
    for selection in ("process", "thread") if args.selection == "both" else (args.selection,):
        for _ in range(args.repeat):
            runs = {}
            for recording in (False, True) if args.recording == "both" else (args.recording == "on",):
                runs[recording] = run_once(args, selection, recording)
                print()
            if len(runs) == 2:
                _compare(runs[False], runs[True])
                print()
    return 0


def _compare(off: dict[str, Any], on: dict[str, Any]) -> None:
    """Recording on vs off: p99 of jitter and latency, within 10 % or 0.2 ms (the host floors beside them)."""
    for key, name in (("command_jitter_ms", "jitter"), ("latency_ms", "latency")):
        a = (off["health"][key] or {}).get("p99")
        b = (on["health"][key] or {}).get("p99")
        if a is None or b is None:
            print(f"recording off vs on, {name} p99: n/a")
            continue
        ok = abs(b - a) <= max(0.2, 0.1 * a)
        print(
            f"recording off vs on, {name} p99: {a:.2f} vs {b:.2f} ms ({'within' if ok else 'NOT within'} 10 % "
            f"or 0.2 ms)"
        )
    floors = [(r["floor"] or {}).get("p99") for r in (off, on)]
    print(
        "host floor p99 (idle 18 ms timer) in the two runs: "
        + " vs ".join("n/a" if f is None else f"{f:.2f} ms" for f in floors)
    )


if __name__ == "__main__":
    raise SystemExit(main())
