"""The operator page at ``/`` and its static files; the service includes :data:`router`.

``GET /`` the page, ``GET /console/static/{name}`` one of the files in ``console/static`` (a fixed list: no
path is ever joined from the request), ``GET /console/info`` where the 3D view listens
(``app.state.console``, the :class:`~console.viewer.ConsoleHandle`, when the service started one).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import FileResponse
from pydantic import BaseModel

STATIC_DIR = Path(__file__).resolve().parent / "static"
MEDIA_TYPES = {".html": "text/html", ".js": "text/javascript", ".css": "text/css"}
STATIC_FILES = {p.name: p for p in STATIC_DIR.iterdir() if p.suffix in MEDIA_TYPES}

router = APIRouter(tags=["console"])


@router.get("/", include_in_schema=False)
def operator_page() -> FileResponse:
    return FileResponse(STATIC_FILES["index.html"], media_type="text/html", headers={"Cache-Control": "no-cache"})


@router.get("/console/static/{name}", include_in_schema=False)
def static_file(name: str) -> FileResponse:
    path = STATIC_FILES.get(name)
    if path is None:
        raise HTTPException(404, f"no console file {name!r}")
    return FileResponse(path, media_type=MEDIA_TYPES[path.suffix], headers={"Cache-Control": "no-cache"})


class ConsoleInfo(BaseModel):
    """``GET /console/info``."""

    viewer_port: int | None
    """The 3D view's port on this host, or null when no console runs."""


@router.get("/console/info", response_model=ConsoleInfo)
def console_info(request: Request) -> dict[str, Any]:
    """``viewer_port``: the 3D view's port on this host, or null when no console runs."""
    handle = getattr(request.app.state, "console", None)
    return {"viewer_port": None if handle is None else int(handle.port)}
