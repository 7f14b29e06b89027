"""The task table (issue 11, item 8): what the Virtual Robot does against a single arm, on simulated time.

Every task of :mod:`server.simulation.tasks` (720° turns about ±x, ±y, ±z at 0.25 rad/s; two pipe orbits at
0.3 rad/s both ways, the orientation fixed or turning with the orbit; a carry from one arm's side to the
other's and back; seeded smooth random 6-dof trajectories) runs with the pair and with each arm alone, in the
service's own ticks on simulated time (:class:`~server.simulation.simulated_session.SimulatedSession`): no
sockets, no sleeps, the evaluator in-process. The operator is never paced (it sends its trajectory every 18 ms
and never waits for the arms; the Virtual Robot may slow it down, counted as slowdown). A checker counts every
violation of the README's guarantees on every tick of every run (joint limits, joint speed per T_c, guard
margins recomputed with robots.collision, a release while no other arm holds the object, the object drifting
from its holder's gripper): it must print 0.

    python -m benchmarks.bench_tasks                      # every task, pair and single arms
    python -m benchmarks.bench_tasks --tasks turn_+z carry --json
    python -m benchmarks.bench_tasks --tasks turn_+z --seconds 30 --no-single
    python -m benchmarks.bench_tasks --tasks turn_+z --no-single --acceleration-limits off

Per task: the oracle's limit from where the service starts (its initial holder on the grasp and IK branch of
:func:`robots.planning.initial_hold.initial_hold`: the limit to compare the pair with) and from any grasp and
branch of that arm (``any``: what a cell that names its ``object.initial_grasp`` for the task could reach;
for the random trajectories the oracle runs on the operator's own poses, progress its time), each arm alone
(progress),
and the pair: progress, holds / time held, transfers, slowdown (time taken for the progress made over the time
at the operator's speed; the smallest speed scale the state showed), the smallest link clearance to obstacles
and the line of sight, the arm–arm clearance, handover phase durations (median / p90: approach start →
released, and approach, grasp, release, retreat), the violations. All times are simulated: no host floor
applies (the wall time of each run is printed for the reader's patience only).
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import logging
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import websockets

from config.loader import load_cell
from robots.feasibility import (
    FeasibilityReport,
    HandoverTiming,
    TaskPath,
    TimedPathTask,
    named_task,
    report_at,
    sample_task,
)
from robots.geometry.se3 import pose_matrix
from robots.planning.initial_hold import initial_hold
from server.app import create_app
from server.http_server import serve_in_thread
from server.simulation.task_runner import (
    STUCK_S,
    TIME_LIMIT_EXTRA_S,
    TIME_LIMIT_FACTOR,
    PathProgress,
    TaskResult,
    run_task,
)
from server.simulation.tasks import TASKS, RandomTask, Task

TOKEN = "bench-tasks"

ORACLE_TASKS = {
    **{f"turn_{s}{a}": f"turn{s}{a}" for s in "+-" for a in "xyz"},
    "orbit_top_fixed": "orbit-",  # over the top first: ω = −rate·(pipe axis), the oracle's orbit−
    "orbit_bottom_fixed": "orbit+",
    "orbit_top_turning": "orbit-turning",
    "orbit_bottom_turning": "orbit+turning",
    "carry": "carry",
}
"""The feasibility oracle's task (``vrobot feasibility CELL TASK``) for each row; the random ones have none."""


def oracle_limits(task: Task) -> tuple[str, str]:
    """The oracle's limits for ``task`` at the task's own rate ("n/a" without an oracle task): how far chained
    handovers can carry it with the service's handover durations, (from where the service starts: its initial
    holder on the grasp and IK branch :func:`initial_hold` gives, the limit to compare the service with; from
    any grasp and branch of the initial holder). The task is sampled once for both."""
    cell = load_cell(task.cell_name)
    name = ORACLE_TASKS.get(task.name)
    path: TaskPath
    if isinstance(task, RandomTask):  # the operator's own trajectory, progress its own time
        path, rate = TimedPathTask(task.name, task.nominal_s, lambda t_s: task.pose_at(cell, t_s)), 1.0
    elif name is None:
        return "n/a", "n/a"
    else:
        path = named_task(cell, name)
        rate = float(getattr(task, "rate_rad_s", None) or getattr(task, "speed_m_s", None) or 0.0)
    geometry = sample_task(cell, path)
    timing = HandoverTiming.from_cell(cell)

    def limit(report: FeasibilityReport) -> str:
        if report.chain.complete:
            return "all"
        if path.progress_unit == "rad":
            return f"{math.degrees(report.limit):.0f}°"
        return f"{100.0 * report.limit / path.length:.0f} %"

    from_start = report_at(geometry, rate, timing, start=initial_hold(cell, geometry.arms))
    return limit(from_start), limit(report_at(geometry, rate, timing))


def _median_p90(values: list[float]) -> str:
    if not values:
        return "—"
    a = np.asarray(values)
    return f"{np.median(a):.2f}/{np.percentile(a, 90):.2f}"


def _mm(x: float) -> str:
    return "—" if x == float("inf") else f"{x:.1f}"


def _row(pair: TaskResult, singles: list[TaskResult], oracle: str, oracle_any: str) -> str:
    alone = " ".join(f"{s.arms.split()[0]}:{s.progress_text}" for s in singles) or "—"
    slow = "—" if pair.slowdown is None else f"{pair.slowdown:.2f}"
    return (
        f"{pair.task:22s} {oracle:>6s} {oracle_any:>6s} {alone:>18s} | "
        f"{pair.progress_text:>6s} {'done' if pair.done else '':4s} "
        f"{pair.holds:3d} {pair.held_s:6.1f} {pair.transfers:3d} {slow:>5s} {pair.min_scale:5.2f} "
        f"{_mm(pair.min_clearance_mm):>6s} {_mm(pair.min_arm_arm_mm):>6s} "
        f"{_median_p90(pair.phases.get('handover', [])):>9s} {_median_p90(pair.phases.get('approach', [])):>9s} "
        f"{_median_p90(pair.phases.get('grasp', [])):>9s} {_median_p90(pair.phases.get('release', [])):>9s} "
        f"{_median_p90(pair.phases.get('retreat', [])):>9s} {_median_p90(pair.phases.get('floor', [])):>9s} "
        f"{pair.violation_summary}"
    )


HEADER = (
    f"{'task':22s} {'oracle':>6s} {'any':>6s} {'single arm':>18s} | {'pair':>6s} {'':4s} {'hld':>3s} "
    f"{'held s':>6s} {'trf':>3s} {'slow':>5s} {'scale':>5s} {'clr mm':>6s} {'arm mm':>6s} {'handover':>9s} "
    f"{'approach':>9s} {'grasp':>9s} {'release':>9s} {'retreat':>9s} {'floor':>9s} violations"
)


@dataclass
class LiveResult:
    """A task against the running service over the WebSocket (real time, the selection worker process)."""

    task: str
    progress_text: str
    done: bool
    end: str
    holds: int
    held_s: float
    transfers: int
    slowdown: float | None
    states: int
    refusals: dict[str, int]
    late_sends: int
    """Operator periods whose message left more than one T_c late (the host's stalls, not the service)."""


async def _live(task: Task, limit_s: float) -> LiveResult:
    cell = load_cell(task.cell_name)
    app = create_app(cell, token=TOKEN, viewer=False)  # as vrobot serve: the selection worker process
    dt = cell.method.timing.comm_period_s
    ticks_per_state = round(cell.method.timing.selection_period_s / dt)
    progress = PathProgress(task.path(cell), window=task.progress_window * ticks_per_state)
    operator = task.operator(cell)
    states: list[dict[str, Any]] = []
    refusals: dict[str, int] = {}
    with serve_in_thread(app) as port:
        async with websockets.connect(f"ws://127.0.0.1:{port}/ws/teleop") as ws:
            await ws.send(json.dumps({"type": "hello", "role": "operator", "token": TOKEN}))
            await ws.send(json.dumps({"type": "resume"}))

            async def receive() -> None:
                async for text in ws:
                    msg = json.loads(text)
                    if msg["type"] == "state":
                        states.append(msg)
                    elif msg["type"] == "error":
                        refusals[msg["code"]] = refusals.get(msg["code"], 0) + 1

            receiver = asyncio.create_task(receive())
            t0 = time.monotonic()
            t_progress, end, late = 0.0, "time limit", 0
            seen = 0
            for k in range(math.ceil(limit_s / dt)):
                delay = t0 + k * dt - time.monotonic()
                if delay > 0:
                    await asyncio.sleep(delay)
                elif delay < -dt:
                    late += 1
                text = operator.message(None, states[-1] if states else None)
                if text is not None:
                    await ws.send(text)
                for st in states[seen:]:
                    T = pose_matrix(st["object"]["position"], st["object"]["orientation"])
                    if progress.update(T):
                        t_progress = time.monotonic() - t0
                seen = len(states)
                if progress.u >= 1.0:
                    end = "done"
                    break
                if time.monotonic() - t0 - t_progress > STUCK_S:
                    reason = next((st["reason"] for st in reversed(states) if st["held"]), None)
                    end = f"stuck {STUCK_S:.0f} s: {reason or 'the object does not follow'}"
                    break
            receiver.cancel()
    period = cell.method.timing.selection_period_s
    live = [st for st in states if st["cycle"] > 1]
    held = [bool(st["held"]) for st in live]
    u = progress.u
    return LiveResult(
        task=task.name,
        progress_text=task.describe_progress(u),
        done=end == "done",
        end=end,
        holds=sum(1 for a, b in zip([False, *held], held, strict=False) if b and not a),
        held_s=period * sum(held),
        transfers=sum(1 for a, b in itertools.pairwise(live) if a["active"] != b["active"]),
        slowdown=t_progress / (u * task.nominal_s) if u > 0 else None,
        states=len(states),
        refusals=refusals,
        late_sends=late,
    )


def run_live(task: Task, *, seconds: float | None = None) -> LiveResult:
    """``task`` against the real service on loopback (uvicorn, WebSocket, worker process), on real time."""
    limit_s = TIME_LIMIT_FACTOR * task.nominal_s + TIME_LIMIT_EXTRA_S if seconds is None else seconds
    return asyncio.run(_live(task, limit_s))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", choices=sorted(TASKS), metavar="NAME", help="default: all")
    parser.add_argument("--seconds", type=float, default=None, help="time limit per run [s] (default 2×nominal+5)")
    parser.add_argument("--no-single", action="store_true", help="skip the single-arm runs")
    parser.add_argument("--json", action="store_true", help="one JSON object per run on stdout instead")
    parser.add_argument(
        "--live",
        action="store_true",
        help="also run the tasks against the service over the WebSocket, on real time (pair only; not carry)",
    )
    parser.add_argument(
        "--acceleration-limits",
        choices=("on", "off"),
        default=None,
        help="the robots' acceleration limits (default: the cell's; off: speed limits only, as before issue 13)",
    )
    parser.add_argument("--log", default="ERROR")
    args = parser.parse_args(argv)
    overrides = (
        None if args.acceleration_limits is None else {"acceleration_limits": args.acceleration_limits == "on"}
    )
    logging.basicConfig(level=args.log, format="%(name)s %(levelname)s %(message)s")
    names = args.tasks or list(TASKS)
    if not args.json:
        print("times in seconds of simulated time; phases median/p90; progress along the task's path")
        print(HEADER)
    total_violations = 0
    wall0 = time.perf_counter()
    for name in names:
        task = TASKS[name]
        pair = run_task(task, seconds=args.seconds, robot_overrides=overrides)
        singles = []
        if not args.no_single:
            singles = [
                run_task(task, arm=r.id, seconds=args.seconds, robot_overrides=overrides)
                for r in load_cell(task.cell_name).robots
            ]
        total_violations += pair.violations + sum(s.violations for s in singles)
        oracle, oracle_any = oracle_limits(task)
        if args.json:
            for r in (pair, *singles):
                print(json.dumps({**r.as_dict(), "oracle_limit": oracle, "oracle_limit_any_start": oracle_any}))
        else:
            print(_row(pair, singles, oracle, oracle_any), flush=True)
            detail = f"    ended: {pair.end}; refusals {pair.refusals or 0}; wall {pair.wall_s:.0f} s"
            if pair.aborted_transfers:
                detail += f"; {pair.aborted_transfers} aborted transfers"
            print(detail)
            for v in pair.first_violations + [v for s in singles for v in s.first_violations]:
                print(f"    VIOLATION {v}")
    if not args.json:
        print(f"violations of the README's guarantees, all runs: {total_violations}")
        print(f"wall time {time.perf_counter() - wall0:.0f} s")
    if args.live:
        if not args.json:
            print("live, against the service over the WebSocket (real time; hold counts per 144 ms state):")
            print(f"{'task':22s} {'pair':>6s} {'':4s} {'hld':>3s} {'held s':>6s} {'trf':>3s} {'slow':>5s} end")
        for name in names:
            task = TASKS[name]
            if not task.operator(load_cell(task.cell_name)).live:
                continue
            lr = run_live(task, seconds=args.seconds)
            if args.json:
                print(json.dumps({"live": True, **lr.__dict__}), flush=True)
            else:
                slow = "—" if lr.slowdown is None else f"{lr.slowdown:.2f}"
                print(
                    f"{lr.task:22s} {lr.progress_text:>6s} {'done' if lr.done else '':4s} {lr.holds:3d} "
                    f"{lr.held_s:6.1f} {lr.transfers:3d} {slow:>5s} {lr.end}; refusals {lr.refusals or 0}; "
                    f"{lr.late_sends} operator periods sent late (host)",
                    flush=True,
                )
    return 1 if total_violations else 0


if __name__ == "__main__":
    sys.exit(main())
