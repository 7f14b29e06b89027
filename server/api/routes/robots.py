"""GET /api/robots, /api/robots/{id}, /api/robots/{id}/history: joints, limits, backend status, indices."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, status

from server.api.deps import ServiceDep
from server.api.schemas import NOT_FOUND, HistoryOut, RobotInfoOut

router = APIRouter(prefix="/api/robots", tags=["robots"])


def _check(service: ServiceDep, robot_id: str) -> None:
    if robot_id not in service.backends:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"no robot {robot_id!r}")


@router.get("", response_model=list[RobotInfoOut])
async def list_robots(service: ServiceDep) -> list[dict[str, Any]]:
    return [service.robot_info(rid) for rid in service.backends]


@router.get("/{robot_id}", response_model=RobotInfoOut, responses=NOT_FOUND)
async def get_robot(robot_id: str, service: ServiceDep) -> dict[str, Any]:
    _check(service, robot_id)
    return service.robot_info(robot_id)


@router.get("/{robot_id}/history", response_model=HistoryOut, responses=NOT_FOUND)
async def get_history(robot_id: str, service: ServiceDep) -> dict[str, Any]:
    """Index values (RJ, Φ, CR, Reval, Q) of the last minute, one entry per selection cycle."""
    _check(service, robot_id)
    return {
        "id": robot_id,
        "period_s": service.selection_period_s,
        "samples": list(service.history[robot_id]),
    }
