"""The state fan-out under load (issue 13's load run): a state is serialised once and shared by every client
and by ``GET /api/state``, a slow client loses its oldest states without holding the others back, and the
REST routes run on the service's event loop (a REST hold stops the backends like any other hold)."""

from __future__ import annotations

import asyncio
import json
import time
from typing import Any

import httpx
import websockets

from config.loader import load_cell
from server.runtime.state_publisher import CLIENT_QUEUE, StatePublisher
from server.teleop.messages import StateMessage
from tests.server.service_harness import TOKEN, running_service


def _drain(q: asyncio.Queue[str]) -> list[str]:
    out = []
    while not q.empty():
        out.append(q.get_nowait())
    return out


def test_a_slow_client_loses_its_oldest_states_and_the_others_get_every_one() -> None:
    async def scenario() -> None:
        pub = StatePublisher()
        slow, fast = pub.subscribe(), pub.subscribe()
        got_fast: list[str] = []
        for cycle in range(3 * CLIENT_QUEUE):
            pub.publish({"type": "state", "cycle": cycle})
            got_fast += _drain(fast)  # this client reads every cycle; the slow one never does
        assert [json.loads(t)["cycle"] for t in got_fast] == list(range(3 * CLIENT_QUEUE))
        kept = _drain(slow)
        assert [json.loads(t)["cycle"] for t in kept] == list(range(2 * CLIENT_QUEUE, 3 * CLIENT_QUEUE))
        # serialised once: both clients hold the very same text object, and so does the snapshot
        message = {"type": "state", "cycle": 99}
        pub.publish(message)
        a, b = fast.get_nowait(), slow.get_nowait()
        assert a is b
        assert pub.last_text_of(message) is a
        # a message that is not the last one published has no text (the caller serialises it itself)
        assert pub.last_text_of({"type": "state", "cycle": 99}) is None
        assert pub.last_text_of(None) is None
        pub.unsubscribe(slow)
        pub.publish({"type": "state", "cycle": 100})
        assert slow.empty()
        assert pub.client_count == 1

    asyncio.run(scenario())


def test_rest_state_is_the_text_the_websocket_clients_got_and_a_rest_hold_stops_the_arms() -> None:
    with running_service(load_cell("inspection")) as (url, app):
        svc = app.state.service
        stops: list[str] = []
        for rid, backend in svc.backends.items():
            original = backend.hold

            async def counted(rid: str = rid, original: Any = original) -> None:
                stops.append(rid)
                await original()

            backend.hold = counted

        async def scenario() -> tuple[list[str], list[str]]:
            texts: list[str] = []
            bodies: list[str] = []
            async with (
                websockets.connect(f"ws://{url}/ws/teleop") as ws,
                httpx.AsyncClient(base_url=f"http://{url}") as client,
            ):
                await ws.send(json.dumps({"type": "hello", "role": "observer"}))
                end = time.monotonic() + 1.2
                while time.monotonic() < end:
                    text = await asyncio.wait_for(ws.recv(), 2.0)
                    assert isinstance(text, str)
                    texts.append(text)
                    if json.loads(text)["type"] == "state":
                        r = await client.get("/api/state")
                        assert r.status_code == 200
                        assert r.headers["content-type"] == "application/json"
                        bodies.append(r.text)
                for _ in range(2):  # a body may be a state published after the last one read: read it too
                    texts.append(str(await asyncio.wait_for(ws.recv(), 2.0)))
                held = await client.post("/api/hold", headers={"Authorization": f"Bearer {TOKEN}"})
                assert held.status_code == 200
                assert held.json()["held"] is True
            return texts, bodies

        texts, bodies = asyncio.run(scenario())
        assert len(bodies) >= 4
        for body in bodies:
            assert body in texts  # the same bytes as a state an observer received, not a re-serialised copy
            StateMessage.model_validate_json(body)
        deadline = time.monotonic() + 2.0
        while sorted(stops) != ["R1", "R2"] and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sorted(stops) == ["R1", "R2"]  # the STOP every hold sends, from a REST hold too
        assert svc.held
        assert svc.hold_reason == "hold requested over REST"


def test_health_timing_percentiles_are_computed_once_per_selection_cycle() -> None:
    from collections import deque
    from types import SimpleNamespace

    from server.api.routes.health import _timing_percentiles

    class Service:  # the attributes /api/health reads
        def __init__(self) -> None:
            self.cycle = 1
            self.command_timer = SimpleNamespace(lateness_s=deque([0.001, 0.002, 0.003]))
            self.metrics = SimpleNamespace(latency_s=deque([0.010]), selection_compute_s=deque())

    svc = Service()
    jitter, latency, compute = _timing_percentiles(svc)
    assert jitter is not None
    assert jitter["p50"] == 2.0
    assert latency == {"p50": 10.0, "p90": 10.0, "p99": 10.0}
    assert compute is None
    svc.command_timer.lateness_s.append(0.100)
    assert _timing_percentiles(svc)[0] == jitter  # the same cycle: the same figures
    svc.cycle = 2
    again = _timing_percentiles(svc)[0]
    assert again is not None
    assert again["p99"] > 90.0  # the next cycle sees the new sample


def test_after_the_startup_freeze_a_full_collection_no_longer_walks_the_core() -> None:
    # in a child process: freezing the test process's heap would keep every later test's garbage cycles
    import subprocess
    import sys

    code = (
        "import gc\n"
        "from config.loader import load_cell\n"
        "from server.runtime.core import build_selection_core\n"
        "from server.runtime.heap_freeze import freeze_startup_heap\n"
        "core = build_selection_core(load_cell('inspection'))\n"
        "gc.collect()\n"
        "before = len(gc.get_objects(generation=2))\n"
        "frozen = freeze_startup_heap('test')\n"
        "after = len(gc.get_objects(generation=2))\n"
        "print(before, frozen, after)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    before, frozen, after = (int(x) for x in out.stdout.split())
    assert before > 100_000  # the core's modules, models and scene: what every full collection walked
    assert frozen >= 0.99 * before
    assert after < before // 100
