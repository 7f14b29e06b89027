"""The host's own timing floor: what no service design can go below on this machine.

Run this before (and next to) the timing benchmarks: `python -m benchmarks.bench_host_floor [--seconds 10]`.
It measures, with nothing of the service loaded:

1. **CPU loss**: one thread spins on ``time.perf_counter`` and records every gap between two consecutive reads
   longer than 0.5 ms. A spinning thread is never waiting, so each gap is time the guest lost the CPU: the
   hypervisor ran another tenant, or the guest kernel ran something else. It prints how often per second the CPU
   is lost for more than 0.5 / 2 / 10 ms and the longest loss. On a dedicated real-time core this is 0 / 0 / 0.
2. **Timer lateness**: an 18 ms ``time.sleep`` loop and the service's own asyncio ``DeadlineTimer`` with no work,
   without and with the precise tail the command loop uses (see server/runtime/deadline_timer.py), lateness
   median / p99 / max. This is the floor of issue #4's command-stream jitter (goal p99 ≤ 2 ms) and adds
   directly to its latency (goal p99 ≤ 20 ms, of which the wait for the next 18 ms tick already takes up to 18).

If the CPU is lost for more than 2 ms several times a second, a p99 below 2 ms is impossible for any process on
this host, and timing numbers taken then are not comparable with numbers taken on a quiet host.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import time

import numpy as np

from server.runtime.deadline_timer import PRECISE_TAIL_S, DeadlineTimer

PERIOD_S = 0.018
"""The service's command period T_c [s]."""


def cpu_loss_s(seconds: float, *, min_gap_s: float = 0.0005) -> list[float]:
    """Gaps [s] longer than ``min_gap_s`` between consecutive clock reads of a thread spinning for ``seconds``."""
    gaps = []
    end = time.perf_counter() + seconds
    last = time.perf_counter()
    while last < end:
        now = time.perf_counter()
        if now - last > min_gap_s:
            gaps.append(now - last)
        last = now
    return gaps


def sleep_lateness_s(seconds: float) -> list[float]:
    """Lateness [s] of each ``time.sleep(PERIOD_S)`` over ``seconds``."""
    out = []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        t0 = time.perf_counter()
        time.sleep(PERIOD_S)
        out.append(max(0.0, time.perf_counter() - t0 - PERIOD_S))
    return out


def deadline_timer_lateness_s(
    seconds: float, *, period_s: float = PERIOD_S, precise_tail_s: float = 0.0
) -> list[float]:
    """Lateness [s] of the service's DeadlineTimer ticking every ``period_s`` with no work, over ``seconds``."""

    async def run() -> list[float]:
        timer = DeadlineTimer(period_s, precise_tail_s=precise_tail_s)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            await timer.wait()
        return list(timer.lateness_s)

    return asyncio.run(run())


def _row(name: str, samples_s: list[float]) -> str:
    a = np.asarray(samples_s) * 1e3
    return f"{name:40s} {np.median(a):8.2f} {np.percentile(a, 99):8.2f} {a.max():8.2f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each of the three probes [s]")
    args = parser.parse_args()
    load = os.getloadavg()
    print(f"host floor, {args.seconds:.0f} s per probe; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    gaps = np.asarray(cpu_loss_s(args.seconds))
    per_s = {t: float(np.sum(gaps > t)) / args.seconds for t in (0.0005, 0.002, 0.010)}
    longest = 1e3 * float(gaps.max()) if gaps.size else 0.0
    print(
        f"CPU lost by a spinning thread: >0.5 ms {per_s[0.0005]:.1f}/s, >2 ms {per_s[0.002]:.1f}/s, "
        f">10 ms {per_s[0.010]:.1f}/s; longest {longest:.1f} ms; "
        f"{100.0 * float(gaps.sum()) / args.seconds:.1f} % of the time"
    )
    print(f"{'18 ms wake-up lateness [ms]':40s} {'median':>8s} {'p99':>8s} {'max':>8s}")
    print(_row("time.sleep loop", sleep_lateness_s(args.seconds)))
    print(_row("DeadlineTimer, asyncio sleep only", deadline_timer_lateness_s(args.seconds)))
    tail = deadline_timer_lateness_s(args.seconds, precise_tail_s=PRECISE_TAIL_S)
    print(_row("DeadlineTimer, precise tail (commands)", tail))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
