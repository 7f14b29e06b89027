"""GET /metrics: the service's figures in Prometheus format (:mod:`server.runtime.prometheus_metrics`)."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from server.api.deps import ServiceDep
from server.runtime.prometheus_metrics import CONTENT_TYPE

router = APIRouter(tags=["metrics"])


@router.get(
    "/metrics",
    response_class=Response,
    responses={200: {"content": {"text/plain": {"schema": {"type": "string"}}}, "description": "Prometheus text"}},
)
async def metrics(service: ServiceDep) -> Response:
    """Jitter, latency and selection-compute histograms, missed deadlines, holds, faults, transfers, clients."""
    return Response(service.prometheus.exposition(), media_type=CONTENT_TYPE)
