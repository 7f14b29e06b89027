"""Record a session of the service on simulated time with a scripted operator (sinusoids) or a built-in demo.

    python -m scripts.record_scripted_session OUT.mcap --cell inspection --seconds 30 \\
        --sine x:0.008:1.3 --sine rz:0.9:0.06
    python -m scripts.record_scripted_session OUT.mcap --cell pipe --demo pipe --seconds 45

Each ``--sine AXIS:AMPLITUDE:FREQUENCY_HZ`` (axis x, y, z [m] or rz [rad]) adds a component to the target's
motion about its start pose. The file is a session recording like a live run's (``vrobot analyze``,
``vrobot replay``, ``vrobot tune`` read it).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from config.loader import load_cell
from server.replay.replay_session import record_simulated_session
from server.simulation.scripted_operator import ScriptedOperator, SineComponent
from server.simulation.simulated_session import SimulatedSession


def record(
    out: Path,
    cell_name: str,
    seconds: float,
    sines: list[SineComponent],
    demo: str | None,
    method_overrides: dict[str, Any] | None = None,
) -> int:
    """Record; return the number of pose messages the service refused (``method_overrides``: as
    :class:`SimulatedSession`'s)."""
    if out.exists():
        out.unlink()
    with SimulatedSession(load_cell(cell_name), demo=demo, method_overrides=method_overrides) as session:
        record_simulated_session(session, out, cell_source=cell_name)
        operator = ScriptedOperator(session, sines) if sines else None
        session.service.recording.operator_session("claimed")
        session.service.recording.operator_input("api", '{"type":"resume"}', None)
        while session.now_s < seconds:
            session.step(before_command=operator)
        session.service.release_operator(session.service.operator, reason="operator disconnected")
        session.step()
        session.service.recording.stop()
    return operator.refused if operator is not None else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--cell", default="inspection")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--demo", default=None, choices=("pipe", "inspection"))
    parser.add_argument("--sine", action="append", default=[], metavar="AXIS:AMPLITUDE:FREQUENCY_HZ")
    args = parser.parse_args()
    logging.basicConfig(level="WARNING", format="%(levelname)s %(name)s: %(message)s")
    sines = []
    for s in args.sine:
        axis, amplitude, frequency = s.split(":")
        sines.append(SineComponent(axis, float(amplitude), float(frequency)))
    refused = record(args.out, args.cell, args.seconds, sines, args.demo)
    print(f"recorded {args.out} ({args.seconds} s simulated; {refused} pose messages refused)")


if __name__ == "__main__":
    main()
