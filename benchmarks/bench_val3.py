"""Val3 link against the controller emulator on loopback: commands per second and reply round trip.

    python -m benchmarks.bench_val3

Two rows per run:
- "link": a bare client sends STOP requests (68-byte JOINT_TRAJ_PT, seq −4) back to back, one outstanding,
  as fast as the link answers: the protocol's ceiling on this host (points would fill the 10-slot buffer).
- "backend T_c": Val3Backend streams a 0.5 Hz sine on every joint (peak 1 rad/s) every T_c; commands/s is the
  rate of points the controller accepted, RTT is request written → reply decoded; lag [rad] is the largest
  joint distance between the commanded and the emulator's joints (median and worst over the run).
Emulator and client share one event loop (and 2 cores with whatever else runs), so these are upper bounds on
latency a separate controller would add to, not a CS8's numbers.
"""

from __future__ import annotations

import asyncio
import time

import numpy as np

from config.schema import GripperConfig, Val3BackendConfig
from server.backends.val3 import simple_message as sm
from server.backends.val3.controller_emulator import ControllerEmulator
from server.backends.val3.rx60_controller import RX60_NOMINAL_SPEED_RAD_S
from server.backends.val3.val3_backend import Val3Backend


def _pct(x: list[float], p: float) -> float:
    return float(np.percentile(np.array(x) * 1e3, p))


async def bench_link(n: int = 3000) -> tuple[float, list[float]]:
    emulator = ControllerEmulator(0, 0)
    await emulator.start()
    r, w = await asyncio.open_connection("127.0.0.1", emulator.motion_port)
    frame = sm.encode(sm.JointTrajPt(seq=sm.SpecialSeq.STOP_TRAJECTORY))
    rtts = []
    t0 = time.perf_counter()
    for _ in range(n):
        t = time.perf_counter()
        w.write(frame)
        await sm.read_message(r)
        rtts.append(time.perf_counter() - t)
    rate = n / (time.perf_counter() - t0)
    w.close()
    await emulator.stop()
    return rate, rtts


async def bench_backend(
    comm_period_s: float, duration_s: float = 3.0
) -> tuple[float, list[float], list[float], int]:
    emulator = ControllerEmulator(0, 0)
    await emulator.start()
    cfg = Val3BackendConfig.model_validate(
        {"motion_port": emulator.motion_port, "state_port": emulator.state_port}
    )
    backend = Val3Backend(
        "R1",
        cfg,
        q_lower=-np.full(6, 2.0),
        q_upper=np.full(6, 2.0),
        v_max=RX60_NOMINAL_SPEED_RAD_S,
        gripper=GripperConfig.model_validate({}),
        comm_period_s=comm_period_s,
    )
    await backend.start()
    backend.reply_rtts_s.clear()
    sent0 = backend.points_sent
    lags: list[float] = []
    t0 = time.monotonic()
    while (t := time.monotonic() - t0) < duration_s:
        q = np.full(6, 1.0 / np.pi) * np.sin(np.pi * t)  # 0.5 Hz, peak speed 1 rad/s
        await backend.send_joint_command(q)
        lags.append(float(np.max(np.abs(q - emulator.q))))
        await asyncio.sleep(comm_period_s)
    rate = (backend.points_sent - sent0) / duration_s
    rtts = list(backend.reply_rtts_s)
    faults = len(backend.fault_log)
    await backend.stop()
    await emulator.stop()
    assert all(p.reply == sm.ReplyCode.SUCCESS for p in emulator.received)
    return rate, rtts, lags, faults


async def main() -> None:
    head = f"{'case':<22}{'cmd/s':>9}{'RTT p50 ms':>12}{'RTT p99 ms':>12}"
    print(head + f"{'lag p50':>9}{'lag max':>9}{'faults':>8}")
    rate, rtts = await bench_link()
    print(f"{'link (STOP requests)':<22}{rate:>9.0f}{_pct(rtts, 50):>12.3f}{_pct(rtts, 99):>12.3f}")
    for tc in (0.018, 0.008, 0.004):
        rate, rtts, lags, faults = await bench_backend(tc)
        name = f"backend T_c={tc * 1e3:.0f} ms"
        lag50, lagmax = float(np.median(lags)), max(lags)
        print(
            f"{name:<22}{rate:>9.1f}{_pct(rtts, 50):>12.3f}{_pct(rtts, 99):>12.3f}"
            f"{lag50:>9.4f}{lagmax:>9.4f}{faults:>8d}"
        )


if __name__ == "__main__":
    asyncio.run(main())
