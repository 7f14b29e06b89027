"""GET /api/state: the last state message (the one every WebSocket client received)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from server.api.deps import ServiceDep
from server.teleop.messages import StateMessage

router = APIRouter(prefix="/api", tags=["state"])


@router.get("/state", response_model=StateMessage, response_model_by_alias=True)
def get_state(service: ServiceDep) -> dict[str, Any]:
    return service.last_state or service.state_message()
