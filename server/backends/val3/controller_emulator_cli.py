"""``vrobot emulate-controller``: run a :class:`ControllerEmulator` with fault switches typed on stdin.

The CLI of :mod:`server.backends.val3.controller_emulator` (the emulator itself is a library class, used by the
tests and by :mod:`server.backends.val3.emulated_cell`); this module talks to the terminal.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import sys

from server.backends.val3.controller_emulator import ControllerEmulator

_CONSOLE_HELP = "commands on stdin: drop | mute | estop | clear | q (print joints) | quit"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (default: loopback)")
    parser.add_argument("--motion-port", type=int, default=11000, help="JOINT_TRAJ_PT service port")
    parser.add_argument("--state-port", type=int, default=11002, help="JOINT_POSITION / STATUS port")
    parser.add_argument(
        "--q-initial", type=float, nargs=6, default=[0.0] * 6, metavar="Q", help="initial joints [rad]"
    )
    parser.add_argument("--buffer-size", type=int, default=10, help="point buffer slots (driver: 10)")
    parser.add_argument("--feedback-period", type=float, default=0.020, help="JOINT_POSITION period [s]")
    parser.add_argument("--speed-override", type=float, default=1.0, help="monitor speed fraction (0, 1]")
    parser.epilog = _CONSOLE_HELP


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    try:
        return asyncio.run(_serve(args))
    except KeyboardInterrupt:
        return 0


async def _serve(args: argparse.Namespace) -> int:
    emulator = ControllerEmulator(
        args.motion_port,
        args.state_port,
        args.host,
        q_initial=args.q_initial,
        buffer_size=args.buffer_size,
        feedback_period_s=args.feedback_period,
        speed_override=args.speed_override,
    )
    await emulator.start()
    print(f"emulating staubli_val3_driver: motion {emulator.motion_port}, state {emulator.state_port}")
    print(_CONSOLE_HELP)
    done = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, done.set)
    console = asyncio.create_task(_console(emulator, done))
    await done.wait()
    console.cancel()
    await emulator.stop()
    return 0


async def _console(emulator: ControllerEmulator, done: asyncio.Event) -> None:
    """Fault switches typed on stdin (no threads: stdin as an asyncio pipe)."""
    loop = asyncio.get_running_loop()
    reader = asyncio.StreamReader()
    try:
        await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin)
    except (ValueError, OSError):  # stdin is not a pipe or tty (e.g. /dev/null): no console
        return
    actions = {
        "drop": emulator.drop_link,
        "mute": emulator.stop_feedback,
        "estop": emulator.e_stop,
        "clear": emulator.clear_faults,
    }
    while line := await reader.readline():
        word = line.decode(errors="replace").strip()
        if word == "quit":
            done.set()
            return
        if word == "q":
            print(" ".join(f"{v:+.4f}" for v in emulator.q))
        elif word in actions:
            actions[word]()
            print(f"ok: {word}")
        elif word:
            print(_CONSOLE_HELP)
