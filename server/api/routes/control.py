"""POST /api/hold, POST /api/resume (operator token)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, status

from server.api.deps import ServiceDep, TokenDep
from server.api.schemas import CONFLICT, UNAUTHORIZED, HoldStateOut
from server.teleop.messages import ProtocolError

router = APIRouter(prefix="/api", tags=["control"])


@router.post("/hold", response_model=HoldStateOut, responses=UNAUTHORIZED)
async def hold(service: ServiceDep, _: TokenDep) -> dict[str, Any]:
    service.hold("hold requested over REST")
    return {"held": True, "reason": service.hold_reason}


@router.post("/resume", response_model=HoldStateOut, responses={**UNAUTHORIZED, **CONFLICT})
async def resume(service: ServiceDep, _: TokenDep) -> dict[str, Any]:
    try:
        service.resume()
    except ProtocolError as e:
        raise HTTPException(status.HTTP_409_CONFLICT, detail=e.to_message()) from None
    return {"held": service.held, "reason": service.hold_reason}
