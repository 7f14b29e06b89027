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


def test_a_precise_timer_never_starts_a_tick_before_its_deadline() -> None:
    """The blocking tail wakes the command loop on its deadline; asyncio alone may not wake it early either,
    but the tail must not overshoot the other way (a tick before its deadline would send a point early)."""

    async def run() -> list[tuple[float, float]]:
        timer = DeadlineTimer(0.01, precise_tail_s=0.0015)
        out = []
        for _ in range(15):
            due = await timer.wait()
            out.append((due, time.monotonic()))
        return out

    ticks = asyncio.run(run())
    assert all(woke >= due for due, woke in ticks), ticks
    steps = [(b[0] - a[0]) / 0.01 for a, b in itertools.pairwise(ticks)]
    assert all(s == pytest.approx(round(s), abs=1e-6) for s in steps), steps


def test_a_tail_as_long_as_the_period_is_refused() -> None:
    with pytest.raises(ValueError, match="precise_tail_s"):
        DeadlineTimer(0.018, precise_tail_s=0.018)


def test_io_that_arrives_during_the_precise_tail_is_handled_before_the_tick() -> None:
    """An operator message read during the tail makes this tick, not the next one (18 ms later)."""

    async def run() -> list[str]:
        loop = asyncio.get_running_loop()
        events: list[str] = []
        timer = DeadlineTimer(0.02, precise_tail_s=0.005)
        due = await timer.wait()
        loop.call_at(due + 0.02 - 0.002, events.append, "message")  # 2 ms before the next deadline: in the tail
        await timer.wait()
        events.append("tick")
        return events

    assert asyncio.run(run()) == ["message", "tick"]
