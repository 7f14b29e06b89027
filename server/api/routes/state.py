"""GET /api/state: the last state message (the one every WebSocket client received)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Response

from server.api.deps import ServiceDep
from server.teleop.messages import StateMessage

router = APIRouter(prefix="/api", tags=["state"])


@router.get("/state", response_model=StateMessage, response_model_by_alias=True)
async def get_state(service: ServiceDep) -> Response | dict[str, Any]:
    """The last published state, as the very text the WebSocket clients got (serialised once per selection
    cycle, not validated and serialised again per request); before the first cycle, a fresh one."""
    text = service.publisher.last_text_of(service.last_state)
    if text is not None:
        return Response(text, media_type="application/json")
    return service.last_state or service.state_message()
