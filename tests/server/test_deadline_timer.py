"""The loops' timer: absolute deadlines, missed ticks counted, and other tasks always run between ticks."""

from __future__ import annotations

import asyncio
import itertools
import time

from server.runtime.deadline_timer import DeadlineTimer


def test_ticks_never_bunch_after_a_stall_and_count_missed_deadlines() -> None:
    """Each tick lets an arm move v_max·T_c: after a stall, ticks must not come back to back."""

    async def run() -> tuple[list[float], int]:
        timer = DeadlineTimer(0.02)
        wakes = []
        for k in range(8):
            await timer.wait()
            wakes.append(time.monotonic())
            if k == 2:
                time.sleep(0.07)  # the loop stalls for 3.5 periods
        return wakes, timer.missed

    wakes, missed = asyncio.run(run())
    gaps = [b - a for a, b in itertools.pairwise(wakes)]
    assert min(gaps) >= 0.02 - 0.0025, gaps  # never two ticks within one period (minus the phase slack)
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
