"""``create_app``: the FastAPI application with the service in its lifespan."""

from __future__ import annotations

import logging
import os
import secrets
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from config.schema import CellConfig
from console import start_console
from console.page_routes import router as page_router
from server.api.errors import install_error_handlers
from server.api.routes import cell as cell_routes
from server.api.routes import control, health, metrics, obstacles, recordings, robots, state
from server.recording.session_recorder import SessionRecorder
from server.runtime.heap_freeze import freeze_startup_heap
from server.teleop import websocket
from server.virtual_robot_service import VirtualRobotService

logger = logging.getLogger(__name__)


APP_DESCRIPTION = "Two Staubli RX60 arms acting as one teleoperated arm (Hernansanz et al., ICAR 2009)."


def resolve_token(cell: CellConfig, token: str | None = None) -> tuple[str, bool]:
    """(token, generated): the given one, else ``VROBOT_TOKEN``, else the cell's, else a new random one."""
    chosen = token or os.environ.get("VROBOT_TOKEN") or cell.server.token
    if chosen:
        return chosen, False
    return secrets.token_urlsafe(18), True


def include_routes(app: FastAPI) -> None:
    """Every REST route, the teleop WebSocket and the operator page (also what ``vrobot schema openapi`` reads)."""
    for module in (state, robots, cell_routes, control, obstacles, health, metrics, recordings):
        app.include_router(module.router)
    app.include_router(websocket.router)
    app.include_router(page_router)


def create_app(
    cell: CellConfig,
    *,
    token: str | None,
    demo: str | None = None,
    viewer: bool = False,
    viewer_host: str = "127.0.0.1",
    selection_worker: bool = True,
    recorder: SessionRecorder | None = None,
    freeze_heap: bool = False,
) -> FastAPI:
    """The service app for ``cell``; ``demo`` plays a built-in trajectory; ``viewer`` starts the console;
    ``selection_worker`` runs the evaluator in its own process (False: in a thread of the service);
    ``recorder`` records the session (None: not recorded); ``freeze_heap``: once started, freeze the
    start-up heap out of the garbage collector (:mod:`server.runtime.heap_freeze`; ``vrobot serve``, not the
    tests, which start many services in one process)."""
    resolved, generated = resolve_token(cell, token)
    if generated:
        logger.warning("no operator token configured; generated one for this run")
    service = VirtualRobotService(cell, token=resolved, selection_worker=selection_worker, recorder=recorder)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        await service.start()
        if demo is not None:
            service.start_demo(demo)
        if viewer:
            app.state.console = start_console(service, host=viewer_host, port=cell.server.viewer_port)
        if freeze_heap:
            freeze_startup_heap("service")
        try:
            yield
        finally:
            service.stop_demo()
            if app.state.console is not None:
                app.state.console.stop()
            await service.stop()

    app = FastAPI(
        title="Virtual Robot",
        description=APP_DESCRIPTION,
        version="0.1.0",
        lifespan=lifespan,
    )
    app.state.service = service
    app.state.token_generated = generated
    app.state.console = None
    install_error_handlers(app)
    include_routes(app)
    return app
