"""The ``/ws/teleop`` endpoint (docs/teleop-protocol.md).

The first message must be ``hello``. ``role: operator`` needs the token (compared with
``secrets.compare_digest``): a missing or wrong token gets an ``unauthorized`` error and the connection is
closed (code 1008). While another operator is connected a second one gets ``operator_taken`` and continues
as an observer. Observers only receive; a command from one gets ``read_only``. Every bad message gets an
``error`` and changes nothing. When the operator's connection ends the Virtual Robot holds at once.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import secrets

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from server.service_api import ServiceApi
from server.teleop.messages import (
    ErrorCode,
    Hello,
    ProtocolError,
    Welcome,
    error_message,
    parse_client_message,
)

logger = logging.getLogger(__name__)

HELLO_TIMEOUT_S = 5.0
"""A client that sends no hello within this time is closed [s]."""

router = APIRouter()


def _welcome(service: ServiceApi, role: str) -> dict[str, object]:
    cell = service.cell
    return Welcome(
        role=role,
        cell=cell.name,
        robots=[r.id for r in cell.robots],
        selection_period_s=service.selection_period_s,
        comm_period_s=service.comm_period_s,
        twist_timeout_s=cell.method.timing.twist_timeout_s,
        max_step_m=cell.server.max_step_m,
        max_step_rad=cell.server.max_step_rad,
        max_linear_speed=cell.server.max_linear_speed,
        max_angular_speed=cell.server.max_angular_speed,
    ).model_dump()


async def _send_states(ws: WebSocket, queue: asyncio.Queue[str]) -> None:
    while True:
        await ws.send_text(await queue.get())


@router.websocket("/ws/teleop")
async def teleop(ws: WebSocket) -> None:
    service: ServiceApi = ws.app.state.service
    await ws.accept()
    try:
        async with asyncio.timeout(HELLO_TIMEOUT_S):
            text = await ws.receive_text()
        hello = parse_client_message(text)
        if not isinstance(hello, Hello):
            raise ProtocolError(ErrorCode.HELLO_REQUIRED, "the first message must be a hello")
    except (TimeoutError, ProtocolError) as e:
        err = e if isinstance(e, ProtocolError) else ProtocolError(ErrorCode.HELLO_REQUIRED, "no hello")
        with contextlib.suppress(Exception):
            await ws.send_json(err.to_message())
            await ws.close(code=1008)
        return
    except WebSocketDisconnect:
        return
    role = "observer"
    if hello.role == "operator":
        token = hello.token or ""
        if not secrets.compare_digest(token.encode(), service.token.encode()):
            await ws.send_json(error_message(ErrorCode.UNAUTHORIZED, "operator role needs the right token"))
            await ws.close(code=1008)
            return
        if service.claim_operator(ws):
            role = "operator"
        else:
            await ws.send_json(
                error_message(ErrorCode.OPERATOR_TAKEN, "another operator is connected; you are an observer")
            )
    queue = service.subscribe()
    sender = asyncio.create_task(_send_states(ws, queue))
    try:
        await ws.send_json(_welcome(service, role))
        if service.last_state is not None:
            last_text = service.publisher.last_text_of(service.last_state)  # the text every client got
            await (ws.send_json(service.last_state) if last_text is None else ws.send_text(last_text))
        while True:
            text = await ws.receive_text()
            try:
                msg = parse_client_message(text)
                if isinstance(msg, Hello):
                    raise ProtocolError(ErrorCode.HELLO_REQUIRED, "hello only once, as the first message")
                if role != "operator":
                    raise ProtocolError(ErrorCode.READ_ONLY, "observers cannot send commands")
            except ProtocolError as e:  # refused before the service saw it: recorded here, as received
                if role == "operator":
                    service.recording.operator_input("websocket", text, str(e.code))
                await ws.send_json(e.to_message())
                continue
            try:
                service.handle_command(msg, raw=text, source="websocket")  # records it, accepted or not
            except ProtocolError as e:
                await ws.send_json(e.to_message())
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        sender.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await sender
        service.unsubscribe(queue)
        if role == "operator":
            service.release_operator(ws)
