"""GET /api/state: the last state message (the one every WebSocket client received)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from server.api.deps import ServiceDep

router = APIRouter(prefix="/api", tags=["state"])


@router.get("/state")
def get_state(service: ServiceDep) -> dict[str, Any]:
    return service.last_state or service.state_message()
