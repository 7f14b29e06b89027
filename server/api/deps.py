"""FastAPI dependencies: the service and the operator token (``Authorization: Bearer <token>``)."""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.virtual_robot_service import VirtualRobotService

_bearer = HTTPBearer(auto_error=False)


def get_service(request: Request) -> VirtualRobotService:
    service: VirtualRobotService = request.app.state.service
    return service


ServiceDep = Annotated[VirtualRobotService, Depends(get_service)]


def require_token(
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
