"""A recorded session of the service on simulated time with a scripted operator (for replay/analyze/tune tests)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from scripts.record_scripted_session import record
from server.simulation.scripted_operator import SineComponent

OPERATOR_13HZ = [
    SineComponent("x", 0.008, 1.3),  # the fastest component: 1.3 Hz, as the paper's operators
    SineComponent("y", 0.03, 0.15),
    SineComponent("rz", 0.9, 0.06),
]


def record_scripted(
    path: Path,
    seconds: float,
    sines: list[SineComponent] | None = None,
    cell: str = "inspection",
    method_overrides: dict[str, Any] | None = None,
) -> Path:
    record(path, cell, seconds, OPERATOR_13HZ if sines is None else sines, None, method_overrides)
    return path
