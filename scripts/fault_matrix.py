"""Reliability campaign, the long part: the fault matrix on the whole service (val3 backends against the
controller emulators, pipe cell, 127.0.0.1 only), each case repeated, its table printed.

Per run: the operator (the package's teleop client) moves the object with a twist stream; the fault is
injected on the arm holding the object (or the service); the time until the Virtual Robot holds is measured;
the fault is cleared and the operator resumes (a working resume: a state not held within 10 s). Over the whole
campaign: every point the controllers received is within the joint limits and at most the speed limit
(velocity fraction ≤ min(v_max / v_nominal)), and every state shows an arm holding the object with its gripper
closed once it has first closed on it (no drop). Bounded: ``--runs`` per case, each step with a timeout;
it stops by itself.

    python -m scripts.fault_matrix [--runs 5] [--cases link_drop,blocked_arm]

Not in this branch: "recording disk full" (the recording is another branch's), listed as such.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

FEEDBACK_TIMEOUT_S = 0.3
"""The backends' feedback watchdog here, as in tests/server/test_service_on_val3.py: the two emulators share
this 2-core host with the service (a real CS8 is not descheduled) [s]."""
HOLD_TIMEOUT_S = 3.0
RESUME_TIMEOUT_S = 10.0
TOKEN = "fault-matrix-token"


@dataclass
class CaseResult:
    runs: int = 0
    held: int = 0
    resumed: int = 0
    time_to_hold_s: list[float] = field(default_factory=list)
    reasons: set[str] = field(default_factory=set)


@dataclass
class Campaign:
    service: Any
    emulators: Any
    url: str
    drops: int = 0
    states: int = 0
    drop_examples: list[str] = field(default_factory=list)

    def holder(self) -> str:
        state = self.service.last_state or {}
        return str(state.get("active") or "R1")


def _inject(c: Campaign, case: str, rid: str) -> Callable[[], None]:
    """Inject ``case`` on ``rid`` now; return how to clear it."""
    em = c.emulators
    if case == "link_drop":
        em.call(rid, "drop_link")
        return lambda: None
    if case == "controller_silent":
        assert em.pid is not None
        os.kill(em.pid, signal.SIGSTOP)
        return lambda: (time.sleep(0.5), os.kill(em.pid, signal.SIGCONT))  # type: ignore[func-returns-value]
    if case == "controller_killed":
        em.stop(rid)
        return lambda: em.start(rid)
    if case == "failure_replies":
        em.call(rid, "fail_requests", True)
        return lambda: em.call(rid, "clear_faults")
    if case == "garbage_bytes":
        em.call(rid, "send_garbage", bytes(range(256)) * 4)
        return lambda: None
    if case == "blocked_arm":
        em.call(rid, "block", True)
        return lambda: em.call(rid, "clear_faults")
    if case == "selection_worker_killed":
        os.kill(c.service.worker.pid, signal.SIGKILL)
        return lambda: None
    raise ValueError(case)


CASES = (
    "operator_drop",
    "link_drop",
    "controller_silent",
    "controller_killed",
    "failure_replies",
    "garbage_bytes",
    "blocked_arm",
    "selection_worker_killed",
)


async def _wait(cond: Callable[[], bool], timeout_s: float) -> float | None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout_s:
            return None
        await asyncio.sleep(0.001)
    return time.monotonic() - t0


async def _operator_run(c: Campaign, case: str, result: CaseResult, run: int) -> None:
    from server.teleop.client import CommandRefusedError, TeleopClient

    svc = c.service
    async with TeleopClient.connect(c.url, token=TOKEN) as op:
        await _resume(op, svc)
        async with op.twist_stream() as twist:
            # back and forth, so that the runs do not walk the object out of the arms' reach (where the target
            # stops, the arms are not commanded to move, and a blocked arm is rightly not a following error)
            sign = 1.0 if run % 2 == 0 else -1.0
            twist.set(linear=(0.0, 0.02 * sign, 0.0), angular=(0.0, 0.0, 0.1 * sign))
            await asyncio.sleep(0.8)
            rid = c.holder()
            t0 = time.monotonic()
            if case == "operator_drop":
                await op.close()
                clear: Callable[[], None] = lambda: None  # noqa: E731
            else:
                clear = _inject(c, case, rid)
            dt = await _wait(lambda: svc.held, HOLD_TIMEOUT_S)
            result.runs += 1
            if dt is not None:
                result.held += 1
                result.time_to_hold_s.append(time.monotonic() - t0 if dt is None else dt)
                result.reasons.add((svc.hold_reason or "")[:60])
            await asyncio.to_thread(clear)
    async with TeleopClient.connect(c.url, token=TOKEN) as op:
        with contextlib.suppress(CommandRefusedError, TimeoutError):
            if await _wait(lambda: not svc.faults and (svc.worker is None or svc.worker.alive), RESUME_TIMEOUT_S):
                pass
            if await _resume(op, svc):
                result.resumed += 1


async def _resume(op: Any, svc: Any) -> bool:
    from server.teleop.client import CommandRefusedError

    end = time.monotonic() + RESUME_TIMEOUT_S
    while time.monotonic() < end:
        try:
            if not svc.held:
                return True
            await op.resume(timeout_s=2.0)
            return True
        except (CommandRefusedError, TimeoutError):
            await asyncio.sleep(0.2)
    return False


def _check_points(c: Campaign, cell: Any) -> int:
    """Points outside the limits or above the speed limit, over every controller's log."""
    from robots.kinematics.arm_model import ArmModel
    from server.backends.val3.rx60_controller import RX60_NOMINAL_SPEED_RAD_S

    bad = 0
    for robot in cell.robots:
        arm = ArmModel(robot, cell.gripper)
        f_max = min(1.0, float(np.min(arm.v_max / np.asarray(RX60_NOMINAL_SPEED_RAD_S))))
        for p in c.emulators.get(robot.id, "received"):
            if p.seq < 0:
                continue
            if np.any(p.q < arm.q_lower - 1e-9) or np.any(p.q > arm.q_upper + 1e-9) or p.velocity > f_max + 1e-9:
                bad += 1
    return bad


async def _watch_states(c: Campaign, stop: asyncio.Event) -> None:
    """Every state while the campaign runs: an arm holds the object with its gripper closed."""
    from server.teleop.client import TeleopClient

    gripped = False
    async with TeleopClient.connect(c.url, role="observer") as obs:
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                s = await obs.next_state(timeout_s=1.0)
                c.states += 1
                held_closed = any(r.holding and r.gripper == "closed" for r in s.robots)
                gripped = gripped or held_closed  # at start-up the holder's gripper is still closing on it
                if gripped and not held_closed:
                    c.drops += 1
                    arms = ", ".join(f"{r.id} holding={r.holding} gripper={r.gripper}" for r in s.robots)
                    c.drop_examples.append(f"cycle {s.cycle} {s.transfer.phase} held={s.held}: {arms}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--cases", default=",".join(CASES))
    args = parser.parse_args(argv)
    cases = [c for c in args.cases.split(",") if c]

    from config.loader import load_cell
    from server.app import create_app
    from server.backends.val3.emulated_cell import EmulatedControllers
    from server.http_server import serve_in_thread

    results = {case: CaseResult() for case in cases}
    with EmulatedControllers(load_cell("pipe")) as emulators:
        cell = emulators.cell(feedback_timeout_s=FEEDBACK_TIMEOUT_S)
        app = create_app(cell, token=TOKEN, viewer=False)
        with serve_in_thread(app, timeout_s=60.0) as port:
            c = Campaign(app.state.service, emulators, f"127.0.0.1:{port}")

            async def campaign() -> None:
                stop = asyncio.Event()
                watcher = asyncio.create_task(_watch_states(c, stop))
                for case in cases:
                    for run in range(args.runs):
                        await asyncio.wait_for(_operator_run(c, case, results[case], run), 60.0)
                stop.set()
                await watcher

            asyncio.run(campaign())
            bad_points = _check_points(c, cell)
    print(f"fault matrix: pipe cell on val3 (controller emulators), {args.runs} runs per case")
    print(f"{'case':<26}{'runs':>5}{'held':>6}{'resumed':>9}   time to hold [ms] median / max   first reason")
    for case, r in results.items():
        t = np.asarray(r.time_to_hold_s) * 1000.0
        times = f"{np.median(t):7.1f} / {np.max(t):7.1f}" if t.size else "      - /       -"
        reason = sorted(r.reasons)[0] if r.reasons else "-"
        print(f"{case:<26}{r.runs:>5}{r.held:>6}{r.resumed:>9}   {times:<32} {reason}")
    print(f"{'recording_disk_full':<26}  n/a (no recording in this branch)")
    print(f"points outside the limits or above the speed limit: {bad_points}")
    print(f"states without an arm holding the object (drops): {c.drops} of {c.states}")
    for example in c.drop_examples[:5]:
        print(f"  {example}")
    ok = bad_points == 0 and c.drops == 0 and all(r.held == r.runs == r.resumed for r in results.values())
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
