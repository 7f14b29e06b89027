"""The loops' timer: absolute deadlines, missed ticks counted, and other tasks always run between ticks."""

from __future__ import annotations

import asyncio
import itertools
import time

import pytest

from server.runtime.deadline_timer import DeadlineTimer


def test_ticks_keep_their_phase_and_count_missed_deadlines() -> None:
    async def run() -> tuple[list[float], int]:
        timer = DeadlineTimer(0.02)
        dues = [await timer.wait() for _ in range(3)]
        time.sleep(0.07)  # the loop stalls for 3.5 periods
        dues.append(await timer.wait())
        return dues, timer.missed

    dues, missed = asyncio.run(run())
    # every tick is due a whole number of periods after the first (a loaded host may skip some, never drift)
    steps = [(b - a) / 0.02 for a, b in itertools.pairwise(dues)]
    assert all(s >= 1.0 - 1e-9 and s == pytest.approx(round(s), abs=1e-6) for s in steps), steps
    assert steps[-1] >= 3.0 - 1e-9  # the 70 ms stall: the ticks due meanwhile were skipped, not run late
    assert missed >= 2


def test_a_late_tick_still_lets_the_other_tasks_run_first() -> None:
    """After a stall, back-to-back ticks without a yield would see every feedback stream as silent."""

    async def run() -> list[str]:
        events: list[str] = []
        timer = DeadlineTimer(0.02)
        await timer.wait()

        async def feedback_reader() -> None:
            while True:
                events.append("feedback")
                await asyncio.sleep(0)

        reader = asyncio.create_task(feedback_reader())
        await asyncio.sleep(0)
        time.sleep(0.05)  # stall: the next deadlines are already past
        events.append("stall")
        for _ in range(3):
            await timer.wait()
            events.append("tick")
        reader.cancel()
        return events

    events = asyncio.run(run())
    after = events[events.index("stall") :]
    ticks = [i for i, e in enumerate(after) if e == "tick"]
    assert all(after[i - 1] == "feedback" for i in ticks), after
