"""The service records its session: what the operator sent, as received; a killed service's file reads back;
an unwritable directory shows in /api/health while the arms keep working; /api/recordings needs the token
to download."""

from __future__ import annotations

import asyncio
import itertools
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
import websockets

from config.loader import load_cell
from server.recording import SessionRecorder, read_recording
from tests.server.service_harness import TOKEN, running_service

REPO = Path(__file__).resolve().parents[3]


async def _operator(url: str) -> Any:
    ws = await websockets.connect(f"ws://{url}/ws/teleop")
    await ws.send(json.dumps({"type": "hello", "role": "operator", "token": TOKEN}))
    assert json.loads(await ws.recv())["role"] == "operator"
    return ws


async def _until(ws: Any, kind: str) -> dict[str, Any]:
    while True:
        msg = json.loads(await asyncio.wait_for(ws.recv(), 3.0))
        if msg["type"] == kind:
            return msg  # type: ignore[no-any-return]


def test_the_session_is_recorded_and_served_with_the_token(tmp_path: Path) -> None:
    recorder = SessionRecorder(tmp_path / "runs", name="session")
    texts = ["{nope", '{"type": "resume"}', '{"type":"twist","linear":[0.01,0,0],"angular":[0,0,0]}']

    with running_service(load_cell("inspection"), recorder=recorder) as (url, _app):

        async def scenario() -> None:
            op = await _operator(url)
            await _until(op, "state")
            await op.send(texts[0])
            assert (await _until(op, "error"))["code"] == "malformed_json"
            for text in texts[1:]:
                await op.send(text)
            for _ in range(4):
                await _until(op, "state")
            await op.close()

        asyncio.run(scenario())
        with httpx.Client(base_url=f"http://{url}") as c:
            health = c.get("/api/health").json()["recording"]
            assert health["error"] is None
            assert health["dropped"] == 0
            assert health["messages"] > 0
            listing = c.get("/api/recordings").json()
            assert [f["name"] for f in listing["files"]] == ["session.mcap"]
            assert listing["files"][0]["recording"] is True
            assert c.get("/api/recordings/session.mcap").status_code == 401
            assert c.get("/api/recordings/..%2Fsecret").status_code in (401, 404)
            auth = {"Authorization": f"Bearer {TOKEN}"}
            assert c.get("/api/recordings/other.mcap", headers=auth).status_code == 404
            got = c.get("/api/recordings/session.mcap", headers=auth)
            assert got.status_code == 200
            assert got.content[:8] == b"\x89MCAP0\r\n"
    r = read_recording(tmp_path / "runs" / "session.mcap")
    assert not r.truncated
    inputs = r.topic("operator/input")
    assert [m["text"] for m in inputs] == texts, "the operator's messages, as received"
    assert [m["error_code"] for m in inputs] == ["malformed_json", None, None]
    assert [m["event"] for m in r.topic("operator/session")] == ["claimed", "released"]
    assert "token" not in r.session["cell"]["server"]
    assert r.session["cell"]["method"]["selection"]["hysteresis_k"] >= 1.0
    assert r.counts["joint/R1/measured"] > 10
    assert r.counts["command/R1/joint"] > 0
    assert r.counts["selection/result"] >= 4
    robots = r.topic("selection/result")[-1]["robots"]
    assert set(robots) == {"R1", "R2"}
    assert {"RJ", "Phi", "CR", "Av", "Reval", "Q", "reason"} <= set(robots["R1"])
    holds = r.topic("event/hold")
    assert holds[-1]["held"]
    assert holds[-1]["latched"]
    assert holds[-1]["reason"] == "operator disconnected"
    assert any(not h["held"] for h in holds)


def test_an_unwritable_directory_shows_in_health_and_the_arms_keep_working(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("a file where the directory should be")
    recorder = SessionRecorder(blocker / "runs")
    with running_service(load_cell("inspection"), recorder=recorder) as (url, app):
        svc = app.state.service  # type: ignore[attr-defined]

        async def scenario() -> None:
            op = await _operator(url)
            await op.send('{"type": "resume"}')
            before = (await _until(op, "state"))["target"]["position"]
            sent = svc.metrics.commands_sent
            for _ in range(15):
                await op.send('{"type":"twist","linear":[0.05,0,0],"angular":[0,0,0]}')
                await asyncio.sleep(0.05)
            after = (await _until(op, "state"))["target"]["position"]
            assert after[0] > before[0] + 0.003, "the operator still moves the object"
            assert svc.metrics.commands_sent > sent, "the arms are still commanded"
            await op.close()

        asyncio.run(scenario())
        with httpx.Client(base_url=f"http://{url}") as c:
            health = c.get("/api/health").json()
        assert health["ok"] is True
        assert "cannot record" in health["recording"]["error"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_sigkilled_service_leaves_a_file_readable_up_to_its_last_chunk(tmp_path: Path) -> None:
    port = _free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "server.serve_command",
            "--demo",
            "inspection",
            "--no-viewer",
            "--port",
            str(port),
            "--token",
            TOKEN,
            "--record-dir",
            str(tmp_path),
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        health: dict[str, Any] = {}
        end = time.monotonic() + 120.0
        with httpx.Client(base_url=f"http://127.0.0.1:{port}") as c:
            while time.monotonic() < end:
                try:
                    health = c.get("/api/health", timeout=2.0).json()
                    if health["recording"]["messages"] > 2000:
                        break
                except httpx.HTTPError:
                    pass
                time.sleep(0.3)
            written = health["recording"]["messages"]
            assert written > 2000, health
            time.sleep(2.5)  # > the writer's flush period: those messages are in the file
        proc.send_signal(signal.SIGKILL)
        proc.wait(10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10.0)
    assert proc.stdout is not None
    printed = proc.stdout.read().decode()
    (path,) = tmp_path.glob("*.mcap")
    assert f"recording into {path}" in printed, "the path is printed at start"
    r = read_recording(path)
    assert r.truncated, "no summary: the process was killed"
    assert sum(r.counts.values()) >= written
    assert r.session["cell"]["name"] == "inspection"
    t = [m["time_s"] for m in r.topic("joint/R1/measured")]
    assert len(t) > 100
    assert all(b >= a for a, b in itertools.pairwise(t))
