"""PUT /api/obstacles/{name}: move an obstacle (operator token); the scene takes it at the next cycle."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, status

from config.schema import Pose
from server.api.deps import ServiceDep, TokenDep

router = APIRouter(prefix="/api/obstacles", tags=["obstacles"])


@router.put("/{name}")
def move_obstacle(name: str, pose: Pose, service: ServiceDep, _: TokenDep) -> dict[str, Any]:
    try:
        service.move_obstacle(name, pose)
    except KeyError:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"no obstacle {name!r}") from None
    return {"name": name, "pose": pose.model_dump(mode="json")}
