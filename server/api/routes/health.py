"""GET /api/health: liveness and the loops' timing (missed deadlines, jitter, command latency)."""

from __future__ import annotations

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


@router.get("/health", response_model=HealthOut)
async def health(service: ServiceDep) -> dict[str, Any]:
    jitter = _percentiles_ms(service.command_timer.lateness_s)
    latency = _percentiles_ms(service.metrics.latency_s)
    compute = _percentiles_ms(service.metrics.selection_compute_s)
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
