"""PUT /api/obstacles/{name}: move an obstacle (operator token); the scene takes it at the next cycle."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, status

from config.schema import Pose
from robots.collision.errors import InvalidPoseError
from server.api.deps import ServiceDep, TokenDep
from server.api.schemas import BAD_REQUEST, NOT_FOUND, UNAUTHORIZED, ObstacleMovedOut

router = APIRouter(prefix="/api/obstacles", tags=["obstacles"])


@router.put("/{name}", response_model=ObstacleMovedOut, responses={**UNAUTHORIZED, **NOT_FOUND, **BAD_REQUEST})
async def move_obstacle(name: str, pose: Pose, service: ServiceDep, _: TokenDep) -> dict[str, Any]:
    try:
        service.move_obstacle(name, pose)
    except KeyError:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"no obstacle {name!r}") from None
    except InvalidPoseError as e:  # defence in depth (Pose is already rigid): FastAPI's 422 body
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            detail=[{"type": "value_error", "loc": ["body"], "msg": str(e), "input": None}],
        ) from None
    return {"name": name, "pose": pose.model_dump(mode="json")}
