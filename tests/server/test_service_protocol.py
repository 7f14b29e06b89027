"""The whole service on loopback, driven by a scripted WebSocket client and REST calls."""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest
import websockets

from config.loader import load_cell
from server.backends.sim_backend import SimBackend
from server.http_server import WS_MAX_SIZE_BYTES
from tests.server.service_harness import TOKEN, running_service


@pytest.fixture(scope="module")
def service() -> Iterator[tuple[str, Any]]:
    with running_service(load_cell("inspection")) as running:
        yield running


async def _hello(url: str, role: str, token: str | None = TOKEN) -> tuple[Any, dict[str, Any]]:
    ws = await websockets.connect(f"ws://{url}/ws/teleop")
    hello: dict[str, Any] = {"type": "hello", "role": role}
    if token is not None:
        hello["token"] = token
    await ws.send(json.dumps(hello))
    return ws, json.loads(await asyncio.wait_for(ws.recv(), 2.0))


async def _next(ws: Any, kind: str, timeout: float = 2.0) -> dict[str, Any]:
    end = time.monotonic() + timeout
    while True:
        msg = json.loads(await asyncio.wait_for(ws.recv(), max(0.01, end - time.monotonic())))
        if msg["type"] == kind:
            return msg  # type: ignore[no-any-return]


async def _drain_until_closed(ws: Any, *, timeout_s: float) -> None:
    """Read (and drop) messages until the connection closes (raises ConnectionClosed) or ``timeout_s`` passes."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        await asyncio.wait_for(ws.recv(), 2.0)


def test_welcome_and_state_every_cycle_with_joints_in_limits(service: tuple[str, Any]) -> None:
    url, app = service

    async def scenario() -> None:
        ws, welcome = await _hello(url, "observer", token=None)
        assert welcome["type"] == "welcome"
        assert welcome["role"] == "observer"
        assert welcome["robots"] == ["R1", "R2"]
        states = [await _next(ws, "state") for _ in range(6)]
        await ws.close()
        cycles = [s["cycle"] for s in states]
        assert cycles == sorted(cycles)
        gaps = np.diff([s["time"] for s in states[1:]])
        # every 144 ms; one gap may carry a stall of this VM (~100 ms), none is short
        assert float(np.median(gaps)) == pytest.approx(0.144, abs=0.02)
        assert np.all(gaps > 0.144 - 0.03)
        assert np.all(gaps < 0.144 + 0.2)
        for s in states:
            assert set(s) >= {"cycle", "time", "active", "transfer", "held", "reason", "object", "target"}
            assert "robots" in s
            assert s["transfer"]["phase"] in {"none", "approach", "grasp", "release", "retreat"}
            for r in s["robots"]:
                lim = app.state.service.limits[r["id"]]
                q = np.array(r["q"])
                assert q.shape == (6,)
                assert np.all(q >= lim.q_lower)
                assert np.all(q <= lim.q_upper)
                assert set(r) >= {"id", "grasp", "holding", "available", "RJ", "Phi", "CR", "Reval", "Q"}

    asyncio.run(scenario())


def test_operator_needs_the_token_and_only_one_at_a_time(service: tuple[str, Any]) -> None:
    url, _ = service

    async def scenario() -> None:
        for token in (None, "wrong"):
            ws, reply = await _hello(url, "operator", token=token)
            assert reply["type"] == "error"
            assert reply["code"] == "unauthorized"
            with pytest.raises(websockets.ConnectionClosed):
                await asyncio.wait_for(ws.recv(), 2.0)
        op, welcome = await _hello(url, "operator")
        assert welcome["role"] == "operator"
        second, reply = await _hello(url, "operator")
        assert reply["code"] == "operator_taken"
        assert json.loads(await second.recv())["role"] == "observer"
        await second.send(json.dumps({"type": "hold"}))
        assert (await _next(second, "error"))["code"] == "read_only"
        await second.close()
        await op.close()

    asyncio.run(scenario())


BAD_INPUTS = [
    ("{nope", "malformed_json"),
    ('{"type": "pose", "position": "here", "orientation": [1, 0, 0, 0]}', "invalid_message"),
    ('{"type": "pose", "position": [NaN, 0, 0.45], "orientation": [1, 0, 0, 0]}', "invalid_message"),
    ('{"type": "twist", "linear": [0, 0, 0], "angular": [0, 0, 0], "frame": "tool"}', "invalid_message"),
    ('{"type": "pose", "position": [0.0, 0.0, 2.45], "orientation": [1, 0, 0, 0]}', "jump"),
    ('{"type": "twist", "linear": [5, 0, 0], "angular": [0, 0, 0]}', "too_fast"),
    ('{"type": "hello", "role": "operator", "token": "x"}', "hello_required"),
]


def test_every_bad_input_gets_an_error_and_changes_nothing(service: tuple[str, Any]) -> None:
    url, app = service

    async def scenario() -> None:
        op, _ = await _hello(url, "operator")
        before = await _next(op, "state")
        svc = app.state.service
        version = svc.target.version
        for text, code in BAD_INPUTS:
            await op.send(text)
            err = await _next(op, "error")
            assert err["code"] in {code, "held"}, (text, err)
            assert err["message"]
        # a pose within one step but that no arm reaches (or the service is held): refused too
        near = {"type": "pose", "position": [0.0, 0.0, 0.47], "orientation": [1, 0, 0, 0]}
        await op.send(json.dumps(near))
        err = await _next(op, "error")
        assert err["code"] in {"unreachable", "held"}
        after = await _next(op, "state")
        assert after["target"] == before["target"]
        assert svc.target.version == version
        await op.close()

    asyncio.run(scenario())


def test_an_oversized_frame_closes_that_connection_and_changes_nothing(service: tuple[str, Any]) -> None:
    """A frame over the server's cap (the configuration ``vrobot serve`` runs) is refused by uvicorn before it
    is buffered: the sender's connection closes with 1009 (so the arms hold, as for any lost operator); the
    service and the other clients carry on."""
    url, app = service

    async def scenario() -> None:
        op, _ = await _hello(url, "operator")
        watcher, _ = await _hello(url, "observer")
        before = await _next(watcher, "state")
        version = app.state.service.target.version
        await op.send(json.dumps({"type": "hold", "pad": "x" * WS_MAX_SIZE_BYTES}))
        with pytest.raises(websockets.ConnectionClosed) as closed:
            await _drain_until_closed(op, timeout_s=3.0)
        assert closed.value.rcvd is not None
        assert closed.value.rcvd.code == 1009
        after = await _next(watcher, "state")
        assert after["cycle"] > before["cycle"]  # the service runs on
        assert after["held"], "the operator's connection is gone: the arms hold"
        assert after["target"] == before["target"]
        assert app.state.service.target.version == version
        await watcher.close()

    asyncio.run(scenario())


def test_rest_endpoints(service: tuple[str, Any]) -> None:
    url, _ = service
    with httpx.Client(base_url=f"http://{url}") as c:
        assert c.get("/api/health").json()["ok"] is True
        state = c.get("/api/state").json()
        assert state["type"] == "state"
        robots = c.get("/api/robots").json()
        assert [r["id"] for r in robots] == ["R1", "R2"]
        r1 = c.get("/api/robots/R1").json()
        assert len(r1["q_lower"]) == 6
        assert r1["backend"]["kind"] == "sim"
        assert c.get("/api/robots/R9").status_code == 404
        assert c.get("/api/robots/R1/history").json()["id"] == "R1"
        cell = c.get("/api/cell").json()
        assert cell["name"] == "inspection"
        assert "token" not in cell["server"]
        assert c.get("/openapi.json").status_code == 200
        pose = {"position": [0.85, 0.05, 0.2], "orientation": [1, 0, 0, 0]}
        assert c.put("/api/obstacles/camera_stand", json=pose).status_code == 401
        assert c.post("/api/hold").status_code == 401
        auth = {"Authorization": f"Bearer {TOKEN}"}
        assert c.put("/api/obstacles/nothing", json=pose, headers=auth).status_code == 404
        short = {"position": [0, 0]}
        assert c.put("/api/obstacles/camera_stand", json=short, headers=auth).status_code == 422
        assert c.put("/api/obstacles/camera_stand", json=pose, headers=auth).status_code == 200
        moved = c.get("/api/cell").json()["obstacles"]
        assert next(o for o in moved if o["name"] == "camera_stand")["pose"]["position"] == [0.85, 0.05, 0.2]
        held = c.post("/api/hold", headers=auth).json()
        assert held["held"] is True


def test_backend_link_lost_holds_and_is_reported() -> None:
    with running_service(load_cell("inspection")) as (url, app):
        backend = app.state.service.backends["R2"]
        assert isinstance(backend, SimBackend)

        async def scenario() -> None:
            ws, _ = await _hello(url, "observer", token=None)
            await _next(ws, "state")
            svc = app.state.service
            backend.fail_link()
            ticks0, t0 = svc.command_timer.ticks, time.monotonic()
            while "R2" not in svc.faults:
                assert time.monotonic() - t0 < 2.0
                await asyncio.sleep(0.002)
            # within one 18 ms comm cycle: counted in the service's own command ticks, not in wall time (this
            # VM can stall the whole process ~100 ms, and then every tick is late alike)
            assert svc.command_timer.ticks - ticks0 <= 2
            state = await _next(ws, "state")
            assert state["held"] is True
            r2 = next(r for r in state["robots"] if r["id"] == "R2")
            assert "link lost" in r2["fault"]
            assert r2["available"] is False
            await ws.close()

        asyncio.run(scenario())
