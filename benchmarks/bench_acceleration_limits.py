"""Acceleration limits on vs off (issue 13 item 2): command-loop jitter and tick time in one run, beside the
host's floor, and each joint's braking distance and time from full speed.

Run: ``python -m benchmarks.bench_acceleration_limits [--seconds S] [--rounds N]``.

1. The host floor: the service's idle ``DeadlineTimer`` (18 ms, precise tail, as the command loop) for S s.
2. N rounds of: S s of a command loop on that timer running :class:`CellController` ticks of
   ``bench_cell_controller_tick``'s scenario (a handover between two RX60s, the target drifting at 5 mm/s,
   idle arms moving) with the acceleration limits **on**, then S s with them **off** (the robots'
   ``acceleration_limits: false``). Alternating shares the host's conditions between the two.
   Jitter: each tick's lateness after its deadline (what the arms see); tick: the controller's own time.
3. Braking from full speed, each joint alone (v = v_max on it, the others at rest): the synchronised stop at
   a_max in 18 ms commands (:func:`robots.planning.joint_acceleration.braking_distance`) and, beside it, the
   continuous v²/(2a) and v/a.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import time
from collections.abc import Iterator

import numpy as np

from benchmarks.bench_cell_controller_tick import TickRecord, bench_cell, scenario
from benchmarks.bench_host_floor import deadline_timer_lateness_s
from robots.compiled import warm_up
from robots.kinematics.arm_model import ArmModel
from robots.planning.joint_acceleration import braking_distance
from server.runtime.deadline_timer import PRECISE_TAIL_S, DeadlineTimer

T_C = 0.018
"""Command period [s]."""


def _endless(acceleration_limits: bool) -> Iterator[TickRecord]:
    cell = bench_cell(acceleration_limits=acceleration_limits)
    while True:
        yield from scenario(cell)


def command_loop(seconds: float, ticks: Iterator[TickRecord]) -> tuple[list[float], list[float]]:
    """(lateness [s] of each tick's wake-up, controller tick times [s]) of ``seconds`` of an 18 ms loop that
    runs one scenario tick per period (the records' own timing is the tick's)."""

    async def run() -> tuple[list[float], list[float]]:
        timer = DeadlineTimer(T_C, precise_tail_s=PRECISE_TAIL_S)
        tick_s: list[float] = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            await timer.wait()
            tick_s.append(next(ticks).elapsed_s)
        return list(timer.lateness_s), tick_s

    return asyncio.run(run())


def _ms(a: list[float], q: float) -> float:
    return 1e3 * float(np.percentile(np.asarray(a), q))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each probe [s]")
    parser.add_argument("--rounds", type=int, default=2, help="on/off pairs")
    args = parser.parse_args()
    warm_up()
    on, off = _endless(True), _endless(False)
    for _ in range(200):  # the first ticks import and memoise (IK, capsules): not timed
        next(on), next(off)
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; {args.seconds:.0f} s per probe")
    floor = deadline_timer_lateness_s(args.seconds, precise_tail_s=PRECISE_TAIL_S)
    print(f"{'probe':34s} {'ticks':>6s} {'jitter p50':>10s} {'p90':>7s} {'p99':>7s} {'max':>7s}  "
          f"{'tick p50':>8s} {'p99':>7s}   [ms]")  # fmt: skip
    print(f"{'host floor (idle DeadlineTimer)':34s} {len(floor):6d} {_ms(floor, 50):10.2f} {_ms(floor, 90):7.2f} "
          f"{_ms(floor, 99):7.2f} {1e3 * max(floor):7.2f}")  # fmt: skip
    for r in range(args.rounds):
        for name, ticks in (("on", on), ("off", off)):
            late, tick = command_loop(args.seconds, ticks)
            label = f"round {r + 1}, acceleration limits {name}"
            print(
                f"{label:34s} {len(late):6d} {_ms(late, 50):10.2f} "
                f"{_ms(late, 90):7.2f} {_ms(late, 99):7.2f} {1e3 * max(late):7.2f}  {_ms(tick, 50):8.3f} "
                f"{_ms(tick, 99):7.3f}"
            )
    floor2 = deadline_timer_lateness_s(args.seconds, precise_tail_s=PRECISE_TAIL_S)
    print(f"{'host floor again':34s} {len(floor2):6d} {_ms(floor2, 50):10.2f} {_ms(floor2, 90):7.2f} "
          f"{_ms(floor2, 99):7.2f} {1e3 * max(floor2):7.2f}")  # fmt: skip

    cell = bench_cell()
    arm = ArmModel(cell.robots[0], cell.gripper)
    print("\nbraking from full speed, one joint at a time (18 ms commands; continuous v²/2a, v/a beside)")
    print(f"{'joint':>5s} {'v_max rad/s':>11s} {'a_max rad/s²':>12s} {'distance rad':>12s} {'deg':>6s} "
          f"{'time s':>6s} {'v²/2a rad':>9s} {'v/a s':>6s}")  # fmt: skip
    for j in range(6):
        v = np.zeros(6)
        v[j] = arm.v_max[j]
        d, t = braking_distance(v, arm.a_max, T_C)
        a = float(arm.a_max[j])
        print(
            f"{'J' + str(j + 1):>5s} {arm.v_max[j]:11.3f} {a:12.1f} {d[j]:12.3f} {np.degrees(d[j]):6.1f} {t:6.3f} "
            f"{arm.v_max[j] ** 2 / (2 * a):9.3f} {arm.v_max[j] / a:6.3f}"
        )
    v_all = np.asarray(arm.v_max, dtype=np.float64)
    d, t = braking_distance(v_all, arm.a_max, T_C)
    print(f"every joint at full speed together: {np.array2string(d, precision=3)} rad in {t:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
