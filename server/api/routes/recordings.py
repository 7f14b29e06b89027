"""GET /api/recordings: the session recordings (MCAP) of the recording directory; GET
/api/recordings/{name}: one file (operator token: a recording holds the operator's whole session)."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from fastapi import APIRouter, HTTPException, status
from fastapi.responses import FileResponse

from server.api.deps import ServiceDep, TokenDep
from server.api.schemas import NOT_FOUND, UNAUTHORIZED, RecordingsOut
from server.recording.retention import recordings_in

router = APIRouter(prefix="/api", tags=["recordings"])


@router.get("/recordings", response_model=RecordingsOut)
def list_recordings(service: ServiceDep) -> dict[str, Any]:
    rec = service.recording.recorder
    current = set(rec.status.parts[-1:])
    files = (
        [
            {
                "name": p.name,
                "bytes": p.stat().st_size,
                "modified_unix_s": p.stat().st_mtime,
                "recording": str(p) in current,
            }
            for p in reversed(recordings_in(rec.directory))
        ]
        if rec.enabled
        else []
    )
    return {"directory": str(rec.directory) if rec.enabled else None, "status": asdict(rec.status), "files": files}


@router.get(
    "/recordings/{name}",
    response_class=FileResponse,
    responses={
        200: {"content": {"application/octet-stream": {}}, "description": "The MCAP file"},
        **UNAUTHORIZED,
        **NOT_FOUND,
    },
)
def download_recording(name: str, service: ServiceDep, _: TokenDep) -> FileResponse:
    rec = service.recording.recorder
    match = next((p for p in recordings_in(rec.directory) if p.name == name), None) if rec.enabled else None
    if match is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"no recording named {name!r}")
    return FileResponse(match, media_type="application/octet-stream", filename=match.name)
