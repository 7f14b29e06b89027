"""The chain look-ahead's cost per selection cycle (``Evaluator.refresh_plan``, robots.selection.chain_lookahead).

The plan runs in the selection worker after each cycle's answer is sent, so it never delays an answer, but it
must finish within the period (T_s = 144 ms) for the next cycle to follow it. This runs the task table's
operators on simulated time (the service's own ticks, ``server.simulation``) and times every plan on the wall
clock and on the thread's CPU clock, beside the host floor of the same run (a fixed numpy workload as long as
the median plan, timed the same two ways: what the host's stalls alone do).

Run: ``python -m benchmarks.bench_chain_lookahead [--tasks turn_+z orbit_bottom_fixed] [--seconds 20]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from robots.selection.chain_lookahead import ChainPlan
from robots.selection.evaluator import Evaluator
from server.simulation.task_runner import run_task
from server.simulation.tasks import TASKS


def _probe(seconds: float, n: int = 30) -> tuple[list[float], list[float]]:
    """A fixed numpy workload of about ``seconds``, timed ``n`` times (wall, CPU)."""
    a = np.random.default_rng(0).standard_normal((64, 64))
    np.linalg.svd(a)  # warm
    t = time.perf_counter()
    for _ in range(50):
        np.linalg.svd(a)
    one = max((time.perf_counter() - t) / 50, 1e-7)
    reps = max(1, int(seconds / one))
    wall, cpu = [], []
    for _ in range(n):
        w, c = time.perf_counter(), time.thread_time()
        for _ in range(reps):
            np.linalg.svd(a)
        wall.append(time.perf_counter() - w)
        cpu.append(time.thread_time() - c)
    return wall, cpu


def _row(name: str, xs: list[float]) -> str:
    if not xs:
        return f"{name:34s}      —"
    v = np.asarray(xs) * 1e3
    return (
        f"{name:34s} n={v.size:5d}  median {np.median(v):6.1f}  p90 {np.percentile(v, 90):6.1f}  "
        f"p99 {np.percentile(v, 99):6.1f}  max {v.max():6.1f} ms"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=["turn_+z", "orbit_bottom_fixed"], choices=sorted(TASKS))
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per task")
    args = ap.parse_args(argv)

    wall: list[float] = []
    cpu: list[float] = []
    original = Evaluator.refresh_plan

    def timed(self: Evaluator) -> ChainPlan | None:
        w, c = time.perf_counter(), time.thread_time()
        plan = original(self)
        if plan is not None:
            wall.append(time.perf_counter() - w)
            cpu.append(time.thread_time() - c)
        return plan

    Evaluator.refresh_plan = timed  # type: ignore[method-assign]
    try:
        for name in args.tasks:
            r = run_task(TASKS[name], seconds=args.seconds)
            what = f"{r.progress_text} in {r.sim_s:.1f} s simulated"
            print(f"{name}: {what}, {r.transfers} transfers, {r.holds} holds")
    finally:
        Evaluator.refresh_plan = original  # type: ignore[method-assign]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(_row("plan, wall clock", wall))
    print(_row("plan, thread CPU", cpu))
    if wall:
        pw, pc = _probe(float(np.median(cpu)))
        print(_row("host probe (same work), wall", pw))
        print(_row("host probe (same work), CPU", pc))
        over = sum(x > 0.144 for x in wall)
        print(f"budget: the selection period, 144 ms; plans over it: {over} of {len(wall)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
