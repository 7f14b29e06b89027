"""GET /api/cell: the cell configuration the service runs (with obstacles where they are now)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from config.schema import CellConfig
from server.api.deps import ServiceDep

router = APIRouter(prefix="/api", tags=["cell"])


@router.get("/cell", response_model=CellConfig, response_model_exclude={"server": {"token"}})
async def get_cell(service: ServiceDep) -> dict[str, Any]:
    data = service.cell.model_dump(mode="json")
    data["server"].pop("token", None)
    for ob in data["obstacles"]:
        ob["pose"] = service.obstacle_poses[ob["name"]].model_dump(mode="json")
    return data
