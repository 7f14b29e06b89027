"""FastAPI dependencies: the service and the operator token (``Authorization: Bearer <token>``).

Both are coroutines, and so is every route that only reads or changes the service: they run on the event loop
the command loop runs on, between its ticks. FastAPI runs a plain ``def`` in its thread pool: each request then
handed the GIL to a worker thread and back (under issue 13's load, 20 REST clients at 10 Hz, a third of the
loop's time went to that hand-off, and a command tick waited for the GIL), and a worker thread changing the
service raced the loop (a REST hold could not start the backends' STOP: no running loop in that thread)."""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.virtual_robot_service import VirtualRobotService

_bearer = HTTPBearer(auto_error=False)


async def get_service(request: Request) -> VirtualRobotService:
    service: VirtualRobotService = request.app.state.service
    return service


ServiceDep = Annotated[VirtualRobotService, Depends(get_service)]


async def require_token(
    service: ServiceDep, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
) -> None:
    """Everything that moves an arm needs the operator token."""
    given = credentials.credentials if credentials is not None else ""
    if not secrets.compare_digest(given.encode(), service.token.encode()):
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            detail="operator token required (Authorization: Bearer <token>)",
            headers={"WWW-Authenticate": "Bearer"},
        )


TokenDep = Annotated[None, Depends(require_token)]
