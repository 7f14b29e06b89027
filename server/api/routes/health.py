"""GET /api/health: liveness and the loops' timing (missed deadlines, jitter, command latency)."""

from __future__ import annotations

import weakref
from collections.abc import Collection
from dataclasses import asdict
from typing import Any

import numpy as np
from fastapi import APIRouter

from server.api.deps import ServiceDep
from server.api.schemas import HealthOut

router = APIRouter(prefix="/api", tags=["health"])


def _percentiles_ms(samples: Collection[float]) -> dict[str, float] | None:
    """Median, p90 and p99 [ms] of recent samples [s]: on a shared host the p99 is the host's, the median and
    p90 are the service's own."""
    if not len(samples):
        return None
    p50, p90, p99 = np.percentile(np.asarray(samples), [50, 90, 99]) * 1000.0
    return {"p50": float(p50), "p90": float(p90), "p99": float(p99)}


_Percentiles = tuple[dict[str, float] | None, dict[str, float] | None, dict[str, float] | None]

_per_cycle: weakref.WeakKeyDictionary[object, tuple[int, _Percentiles]] = weakref.WeakKeyDictionary()
"""service → (selection cycle, its jitter, latency and selection-compute percentiles)."""


def _timing_percentiles(service: Any) -> _Percentiles:
    """Jitter, latency and selection-compute percentiles [ms], computed once per selection cycle: a poll
    runs on the command loop's event loop, and sorting 4096 + 4096 + 1024 samples for each of 10 polls a
    second (issue 13's load: 20 clients, every other request a health) is the loop's time for nothing new."""
    cached = _per_cycle.get(service)
    if cached is not None and cached[0] == service.cycle:
        return cached[1]
    fresh = (
        _percentiles_ms(service.command_timer.lateness_s),
        _percentiles_ms(service.metrics.latency_s),
        _percentiles_ms(service.metrics.selection_compute_s),
    )
    _per_cycle[service] = (service.cycle, fresh)
    return fresh


@router.get("/health", response_model=HealthOut)
async def health(service: ServiceDep) -> dict[str, Any]:
    """Liveness, hold and faults now; the timing percentiles as of this selection cycle (at most T_s old)."""
    jitter, latency, compute = _timing_percentiles(service)
    return {
        "ok": True,
        "core": service.core_error or "loaded",
        "held": service.held,
        "reason": service.hold_reason,
        "faults": service.faults,
        "clients": service.client_count,
        "operator_connected": service.operator is not None,
        "cycle": service.cycle,
        "command_ticks": service.command_timer.ticks,
        "command_missed": service.command_timer.missed,
        "command_jitter_p99_ms": None if jitter is None else jitter["p99"],
        "command_jitter_ms": jitter,
        "selection_missed": service.selection_timer.missed,
        "selection_compute_p99_ms": None if compute is None else compute["p99"],
        "selection_compute_ms": compute,
        "latency_p99_ms": None if latency is None else latency["p99"],
        "latency_ms": latency,
        "recording": asdict(service.recording.recorder.status),
    }
