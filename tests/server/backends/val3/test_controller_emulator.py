"""The emulator behaves like staubli_val3_driver: reply rules, buffer, movej timing, STOP, feedback rates."""

from __future__ import annotations

import asyncio
import struct
import time
from collections.abc import Coroutine
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from server.backends.val3 import simple_message as sm
from server.backends.val3.controller_emulator import ControllerEmulator
from server.backends.val3.rx60_controller import RX60_NOMINAL_SPEED_RAD_S
from server.backends.val3.velocity_fraction import velocity_fraction


def run(coro: Coroutine[Any, Any, None]) -> None:
    asyncio.run(asyncio.wait_for(coro, 20.0))


class Client:
    """A bare simple_message client (what the ROS industrial_robot_client does)."""

    def __init__(self, emulator: ControllerEmulator) -> None:
        self.emulator = emulator

    async def __aenter__(self) -> Client:
        self.m_r, self.m_w = await asyncio.open_connection("127.0.0.1", self.emulator.motion_port)
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.m_w.close()

    async def request(self, seq: int, q: list[float], velocity: float = 1.0) -> sm.JointTrajPt:
        self.m_w.write(sm.encode(sm.JointTrajPt(seq=seq, joints=sm.joints_from_q(q), velocity=velocity)))
        reply = await asyncio.wait_for(sm.read_message(self.m_r), 1.0)
        assert isinstance(reply, sm.JointTrajPt)
        return reply

    async def raw(self, data: bytes) -> sm.Message:
        self.m_w.write(data)
        return await asyncio.wait_for(sm.read_message(self.m_r), 1.0)


def test_reply_rules() -> None:
    async def go() -> None:
        emulator = ControllerEmulator(0, 0, buffer_size=3)
        await emulator.start()
        try:
            async with Client(emulator) as c:
                ok = await c.request(5, [0.01] * 6, 0.5)
                assert ok == sm.JointTrajPt(
                    seq=5, comm_type=sm.CommType.SERVICE_REPLY, reply_code=sm.ReplyCode.SUCCESS
                )
                # out of the manual range (J5 −109.5°), velocity ≤ 0 → FAILURE, nothing buffered
                assert (await c.request(6, [0, 0, 0, 0, -1.95, 0])).reply_code == sm.ReplyCode.FAILURE
                assert (await c.request(7, [0.0] * 6, 0.0)).reply_code == sm.ReplyCode.FAILURE
                assert emulator.buffer_occupancy == 1
                # J4 at 4 rad: beyond the service's ±3.1 but inside the controller's ±270° → accepted
                assert (await c.request(8, [0, 0, 0, 4.0, 0, 0], 0.01)).reply_code == sm.ReplyCode.SUCCESS
                assert (await c.request(9, [0.0] * 6, 0.01)).reply_code == sm.ReplyCode.SUCCESS
                full = await c.request(10, [0.1] * 6, 0.01)  # 3 slots taken
                assert full.reply_code == sm.ReplyCode.FAILURE
                assert full.seq == 10
                stop = await c.request(-4, [0.0] * 6)
                assert stop.reply_code == sm.ReplyCode.SUCCESS
                assert emulator.buffer_occupancy == 0
                q_stop = emulator.q
                await asyncio.sleep(0.06)
                np.testing.assert_allclose(emulator.q, q_stop)  # STOP: the arm stays where it was
                # an undecodable body (JOINT_POSITION as a request, NaN joint) → FAILURE, link stays up
                bad = struct.pack("<iiii", 56, 10, 2, 0) + struct.pack("<i10f", 1, *[0.0] * 10)
                assert (await c.raw(bad)).reply_code == sm.ReplyCode.FAILURE  # type: ignore[union-attr]
                nan = struct.pack("<iiii", 64, 11, 2, 0) + struct.pack("<i12f", 1, float("nan"), *[0.0] * 11)
                assert (await c.raw(nan)).reply_code == sm.ReplyCode.FAILURE  # type: ignore[union-attr]
                assert (await c.request(11, [0.0] * 6, 1.0)).reply_code == sm.ReplyCode.SUCCESS
                # a length prefix out of range leaves no frame boundary: the link is closed
                c.m_w.write(struct.pack("<i", 10_000_000))
                with pytest.raises(sm.ConnectionClosedError):
                    await asyncio.wait_for(sm.read_message(c.m_r), 1.0)
        finally:
            await emulator.stop()

    run(go())


def test_movej_timing_and_order() -> None:
    async def go() -> None:
        emulator = ControllerEmulator(0, 0)
        await emulator.start()
        try:
            async with Client(emulator) as c:
                # J1 by 0.5 rad at 50 %: T = 0.5 / (0.5 · 287°/s) = 0.1996 s, joint 2 arrives at the same time
                t0 = time.monotonic()
                await c.request(0, [0.5, 0.1, 0, 0, 0, 0], 0.5)
                await c.request(1, [0.0] * 6, 1.0)
                mid = None
                while emulator.buffer_occupancy:
                    await asyncio.sleep(0.002)
                    q = emulator.q
                    if mid is None and emulator.buffer_occupancy == 2 and 0.05 < q[0] < 0.45:
                        mid = q  # during the first move
                t = time.monotonic() - t0
                assert mid is not None
                assert mid[1] / mid[0] == pytest.approx(0.2, rel=1e-6)  # joint interpolated together
                # 0.1996 s out and 0.0998 s back, on a 20 ms tick
                assert 0.29 < t < 0.40
                np.testing.assert_allclose(emulator.q, 0.0)
        finally:
            await emulator.stop()

    run(go())


def test_feedback_rates_and_status() -> None:
    async def go() -> None:
        emulator = ControllerEmulator(0, 0, q_initial=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
        await emulator.start()
        try:
            reader, writer = await asyncio.open_connection("127.0.0.1", emulator.state_port)
            msgs: list[sm.Message] = []
            t0 = time.monotonic()
            while time.monotonic() - t0 < 0.5:
                msgs.append(await asyncio.wait_for(sm.read_message(reader), 0.2))
            positions = [m for m in msgs if isinstance(m, sm.JointPosition)]
            statuses = [m for m in msgs if isinstance(m, sm.Status)]
            # 50 Hz: 25 in 0.5 s; this VM can stall a process for ~100 ms (5 reports), never add reports
            assert 15 <= len(positions) <= 27
            assert 2 <= len(statuses) <= 6  # every 5th cycle
            assert len(positions) >= 4 * len(statuses) - 4
            np.testing.assert_allclose(positions[-1].joints[:6], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], atol=1e-6)
            assert positions[-1].joints[6:] == (0.0,) * 4
            assert statuses[-1].e_stopped == sm.TriState.FALSE
            assert statuses[-1].drives_powered == sm.TriState.TRUE
            emulator.e_stop()
            status = None
            while status is None or status.e_stopped != sm.TriState.TRUE:
                m = await asyncio.wait_for(sm.read_message(reader), 0.2)
                status = m if isinstance(m, sm.Status) else status
            assert status.motion_possible == sm.TriState.FALSE
            writer.close()
        finally:
            await emulator.stop()

    run(go())


@given(
    st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6),
    st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6),
    st.floats(0.004, 0.2),
)
def test_velocity_fraction_keeps_pace_and_speed_limits(a: list[float], b: list[float], period: float) -> None:
    v = RX60_NOMINAL_SPEED_RAD_S
    speed = velocity_fraction(a, b, v_nominal_rad_s=v, period_s=period, f_max=0.8)
    assert 0.01 <= speed.velocity <= 0.8
    dq = np.abs(np.subtract(b, a))
    f_top = float(np.nextafter(np.float32(0.8), np.float32(0.0)))  # float32(0.8) > 0.8: the clamp sends this
    # every joint moves at most f · v_nom (it arrives with the slowest joint)
    if speed.duration_s > 0:
        assert np.all(dq / speed.duration_s <= speed.velocity * v * (1 + 1e-9))
    if speed.velocity < f_top:  # unclamped above: the move completes within the period
        assert speed.duration_s <= period * (1 + 1e-9)
    if 0.01 < speed.velocity < f_top:  # and no slower fraction would
        assert speed.duration_s == pytest.approx(period)
