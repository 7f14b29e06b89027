"""Every message and response the service sends matches its model; the OpenAPI documents every status code;
``vrobot schema`` writes schemas that accept what the service sends and refuse what it refuses."""

from __future__ import annotations

import asyncio
import io
import json
from collections.abc import Iterator
from contextlib import redirect_stdout
from typing import Any

import httpx
import jsonschema
import pytest
import websockets
import yaml

from config.loader import load_cell, resolve_cell_path
from server.api.schemas import HealthOut, HistoryOut, RobotInfoOut
from server.cli import main as vrobot
from server.teleop.messages import ErrorMessage, StateMessage, Welcome, server_message_adapter
from tests.server.service_harness import TOKEN, running_service


@pytest.fixture(scope="module")
def service() -> Iterator[tuple[str, Any]]:
    with running_service(load_cell("inspection")) as running:
        yield running


def _schema(which: str) -> dict[str, Any]:
    out = io.StringIO()
    with redirect_stdout(out):
        assert vrobot(["schema", which]) == 0
    return json.loads(out.getvalue())  # type: ignore[no-any-return]


def test_every_websocket_message_is_a_model_and_matches_the_published_schema(service: tuple[str, Any]) -> None:
    url, _ = service
    protocol = jsonschema.Draft202012Validator(_schema("protocol"))

    async def scenario() -> list[dict[str, Any]]:
        async with websockets.connect(f"ws://{url}/ws/teleop") as ws:
            await ws.send(json.dumps({"type": "hello", "role": "operator", "token": TOKEN}))
            got = [json.loads(await ws.recv()) for _ in range(3)]  # welcome, the last state, a state
            for bad in ("{nope", '{"type": "twist", "linear": [9, 0, 0], "angular": [0, 0, 0]}', '{"type": "x"}'):
                await ws.send(bad)
            while sum(m["type"] == "error" for m in got) < 3:
                got.append(json.loads(await asyncio.wait_for(ws.recv(), 2.0)))
            return got

    messages = asyncio.run(scenario())
    kinds = {m["type"] for m in messages}
    assert kinds == {"welcome", "state", "error"}
    for m in messages:
        typed = server_message_adapter.validate_python(m)
        assert isinstance(typed, Welcome | StateMessage | ErrorMessage)
        protocol.validate(m)
    # the schema is not a rubber stamp: a state with a 5-joint arm, or an unknown error code, is refused
    state = next(m for m in messages if m["type"] == "state")
    broken = json.loads(json.dumps(state))
    broken["robots"][0]["q"] = broken["robots"][0]["q"][:5]
    with pytest.raises(jsonschema.ValidationError):
        protocol.validate(broken)
    with pytest.raises(jsonschema.ValidationError):
        protocol.validate({"type": "error", "code": "oops", "message": "x"})


def test_rest_responses_match_their_models_and_errors_are_documented(service: tuple[str, Any]) -> None:
    url, app = service
    base = f"http://{url}"
    openapi = httpx.get(f"{base}/openapi.json").json()
    paths = openapi["paths"]
    for path, method in (("/api/hold", "post"), ("/api/resume", "post"), ("/api/obstacles/{name}", "put")):
        assert "401" in paths[path][method]["responses"], path
    assert "409" in paths["/api/resume"]["post"]["responses"]
    assert {"400", "404", "422"} <= set(paths["/api/obstacles/{name}"]["put"]["responses"])
    assert "404" in paths["/api/robots/{robot_id}"]["get"]["responses"]
    for path in ("/api/state", "/api/health", "/api/robots/{robot_id}", "/api/cell"):
        assert "$ref" in json.dumps(paths[path]["get"]["responses"]["200"]), f"{path} has no response model"

    StateMessage.model_validate(httpx.get(f"{base}/api/state").json())
    HealthOut.model_validate(httpx.get(f"{base}/api/health").json())
    RobotInfoOut.model_validate(httpx.get(f"{base}/api/robots/R1").json())
    HistoryOut.model_validate(httpx.get(f"{base}/api/robots/R1/history").json())
    assert "token" not in httpx.get(f"{base}/api/cell").json()["server"]
    assert httpx.get(f"{base}/api/robots/R9").status_code == 404
    assert httpx.post(f"{base}/api/hold").status_code == 401

    svc = app.state.service
    name = svc.cell.obstacles[0].name
    before = svc.obstacle_poses[name]
    auth = {"Authorization": f"Bearer {TOKEN}"}
    for body in (
        {"position": [0.0, 0.0, False]},  # a boolean is not a number
        {"orientation": [0.0, 0.0, 0.0, 0.0]},
        {"orientation": [1.0, 0.0, 0.0]},
    ):
        r = httpx.put(f"{base}/api/obstacles/{name}", json=body, headers=auth)
        assert r.status_code == 422, body
        assert svc.obstacle_poses[name] == before
    # bytes that are not JSON: 400 with a JSON content type, 422 without (FastAPI's default handler answered
    # the latter with a 500), the obstacle unchanged
    json_type = {**auth, "Content-Type": "application/json"}
    assert httpx.put(f"{base}/api/obstacles/{name}", content=b"\xff{", headers=json_type).status_code == 400
    assert httpx.put(f"{base}/api/obstacles/{name}", content=b"\xff{", headers=auth).status_code == 422
    assert svc.obstacle_poses[name] == before
    # components near the float limit are a direction too: normalised without overflow, accepted
    huge = {"orientation": [-1.7976931348623157e308, 0.0, -1.7976931348623155e308, 3.0e16]}
    r = httpx.put(f"{base}/api/obstacles/{name}", json={**before.model_dump(mode="json"), **huge}, headers=auth)
    assert r.status_code == 200
    w, x, y, z = r.json()["pose"]["orientation"]
    assert w * w + x * x + y * y + z * z == pytest.approx(1.0)
    assert httpx.put(f"{base}/api/obstacles/{name}", json=before.model_dump(mode="json"), headers=auth).is_success


def test_the_cell_schema_accepts_the_shipped_cells_and_refuses_what_the_loader_refuses() -> None:
    validator = jsonschema.Draft202012Validator(_schema("cell"))
    for name in ("inspection", "pipe"):
        data = yaml.safe_load(resolve_cell_path(name).read_text(encoding="utf-8"))
        validator.validate(data)
    data = yaml.safe_load(resolve_cell_path("inspection").read_text(encoding="utf-8"))
    data["robots"][1]["base"]["position"][1] = "left"
    errors = list(validator.iter_errors(data))
    assert errors
    assert any(list(e.absolute_path)[:4] == ["robots", 1, "base", "position"] for e in errors)
