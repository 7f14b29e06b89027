"""Does the console slow the service's loops? Selection (T_s = 144 ms) and command (T_c = 18 ms) loop
lateness and missed deadlines with 0 and with 5 open consoles.

Each console is a viser client connected to the console's port with the ``websockets`` package exactly as a
browser tab does (viser subprotocol, reading every scene/GUI message it is sent), while the service runs
the pipe cell on simulated arms with the console refreshing every cycle. Run:

    python -m benchmarks.bench_console [--seconds 15]
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import socket
import threading
import time
from typing import Any

import numpy as np
import viser
import websockets

from config.loader import load_cell
from console.viewer import ConsoleHandle, start_console
from server.app import create_app
from server.http_server import serve_in_thread


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _viser_client(port: int, stop: asyncio.Event, counter: list[int]) -> None:
    async with websockets.connect(
        f"ws://127.0.0.1:{port}",
        subprotocols=[f"viser-v{viser.__version__}"],
        max_size=None,  # type: ignore[list-item]
    ) as ws:
        while not stop.is_set():
            try:
                await asyncio.wait_for(ws.recv(), 0.2)
                counter[0] += 1
            except TimeoutError:
                pass


def _clients_thread(port: int, n: int, stop_flag: threading.Event, counter: list[int]) -> threading.Thread:
    def run() -> None:
        async def main() -> None:
            stop = asyncio.Event()
            tasks = [asyncio.create_task(_viser_client(port, stop, counter)) for _ in range(n)]
            while not stop_flag.is_set():
                await asyncio.sleep(0.1)
            stop.set()
            await asyncio.gather(*tasks, return_exceptions=True)

        asyncio.run(main())

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def measure(n_consoles: int | None, seconds: float) -> dict[str, float | int | str]:
    """Loop statistics over ``seconds`` [s]; ``n_consoles=None`` runs the service without the console."""
    cell = load_cell("config/pipe.yaml")
    app = create_app(cell, token="bench", viewer=False)
    service = app.state.service
    with serve_in_thread(app, ready=lambda: bool(service._tasks), log_level="error"):
        return _measure(service, n_consoles, seconds)


def _measure(service: Any, n_consoles: int | None, seconds: float) -> dict[str, float | int | str]:
    loop = service._tasks[0].get_loop()

    async def start() -> ConsoleHandle:
        return start_console(service, host="127.0.0.1", port=_free_port())

    handle = asyncio.run_coroutine_threadsafe(start(), loop).result(30.0) if n_consoles is not None else None
    stop_flag = threading.Event()
    counter = [0]
    clients = _clients_thread(handle.port, n_consoles, stop_flag, counter) if handle and n_consoles else None
    time.sleep(2.0)  # connect, receive the scene
    sel, cmd = service.selection_timer, service.command_timer
    sel_missed0, cmd_missed0, sel_n0, cmd_n0 = sel.missed, cmd.missed, sel.ticks, cmd.ticks
    drawn0, msgs0 = (handle.cycles_drawn if handle else 0), counter[0]
    time.sleep(seconds)
    sel_late = np.array(list(sel.lateness_s)[-(sel.ticks - sel_n0) :]) * 1e3
    cmd_late = np.array(list(cmd.lateness_s)[-(cmd.ticks - cmd_n0) :]) * 1e3
    out = {
        "consoles": "off" if n_consoles is None else n_consoles,
        "sel_ticks": sel.ticks - sel_n0,
        "sel_missed": sel.missed - sel_missed0,
        "sel_late_p50_ms": float(np.percentile(sel_late, 50)),
        "sel_late_p99_ms": float(np.percentile(sel_late, 99)),
        "sel_late_max_ms": float(sel_late.max()),
        "cmd_missed": cmd.missed - cmd_missed0,
        "cmd_late_p99_ms": float(np.percentile(cmd_late, 99)),
        "cmd_late_max_ms": float(cmd_late.max()),
        "frames_drawn": (handle.cycles_drawn if handle else 0) - drawn0,
        "client_msgs": counter[0] - msgs0,
    }
    stop_flag.set()
    if clients is not None:
        clients.join(5.0)
    if handle is not None:
        handle.stop()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=15.0)
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    rows = [measure(n, args.seconds) for n in (None, 0, 5)]
    cols = list(rows[0])
    print(" | ".join(f"{c:>15}" for c in cols))
    for r in rows:
        print(" | ".join(f"{r[c]:>15.2f}" if isinstance(r[c], float) else f"{r[c]:>15}" for c in cols))


if __name__ == "__main__":
    main()
