"""The package's teleop client against the real service on loopback; /metrics counts what the client did."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest

from config.loader import load_cell
from server.teleop.client import (
    CommandRefusedError,
    OperatorTakenError,
    TeleopClient,
    UnauthorizedError,
)
from server.teleop.messages import StateMessage
from tests.server.service_harness import TOKEN, running_service


@pytest.fixture(scope="module")
def service() -> Iterator[tuple[str, Any]]:
    with running_service(load_cell("inspection")) as running:
        yield running


def _metric(url: str, name: str) -> float:
    for line in httpx.get(f"http://{url}/metrics").text.splitlines():
        if line.startswith(name + " ") or (line.startswith(name + "{") and line.split(" ")[0] == name):
            return float(line.rsplit(" ", 1)[1])
    return 0.0


def test_connect_twist_stream_hold_resume_and_typed_states(service: tuple[str, Any]) -> None:
    url, app = service
    svc = app.state.service

    async def scenario() -> None:
        async with TeleopClient.connect(url, token=TOKEN) as robot:
            assert robot.welcome.role == "operator"
            assert robot.welcome.robots == ["R1", "R2"]
            state = await robot.next_state()
            assert isinstance(state, StateMessage)
            if state.held:
                await robot.resume()
            start = np.array((await robot.fresh_state()).target.position)
            async with robot.twist_stream() as twist:
                twist.set(linear=(0.0, 0.02, 0.0))
                await asyncio.sleep(1.5)  # 7 times the deadman's 0.2 s: the stream keeps feeding it
                assert not svc.held
            moved = np.array((await robot.fresh_state()).target.position) - start
            assert moved[1] == pytest.approx(0.03, abs=0.012)  # 0.02 m/s for ~1.5 s
            assert abs(moved[0]) < 1e-6
            held = await robot.hold()
            assert held.held
            assert held.reason == "operator hold"
            await robot.twist((0.0, 0.01, 0.0), (0.0, 0.0, 0.0))
            with pytest.raises(CommandRefusedError) as refused:
                await robot.fresh_state()
            assert refused.value.code == "held"
            assert not (await robot.resume()).held
            seen = 0
            async for s in robot.states():
                assert isinstance(s, StateMessage)
                seen += 1
                if seen == 3:
                    break

    holds_before = _metric(url, 'vrobot_holds_total{reason="operator"}')
    asyncio.run(scenario())
    assert _metric(url, 'vrobot_holds_total{reason="operator"}') == holds_before + 1
    # the client's closing is the operator's disconnection: a hold of that kind
    assert _metric(url, 'vrobot_holds_total{reason="operator_disconnected"}') >= 1
    assert _metric(url, "vrobot_command_jitter_seconds_count") > 100
    assert _metric(url, "vrobot_command_latency_seconds_count") > 10  # twists → joint commands
    assert _metric(url, "vrobot_operator_connected") == 0


def test_refusals_are_exceptions(service: tuple[str, Any]) -> None:
    url, _ = service

    async def scenario() -> None:
        with pytest.raises(UnauthorizedError):
            async with TeleopClient.connect(url, token="wrong"):
                pass
        async with TeleopClient.connect(url, token=TOKEN) as op:
            with pytest.raises(OperatorTakenError):
                async with TeleopClient.connect(url, token=TOKEN):
                    pass
            async with TeleopClient.connect(url, token=TOKEN, allow_observer=True) as second:
                assert second.welcome.role == "observer"
                assert _metric(url, "vrobot_clients") == 2
            await op.next_state()
            await op.pose((0.0, 0.0, 3.0), (1.0, 0.0, 0.0, 0.0))
            with pytest.raises(CommandRefusedError) as jump:
                await op.fresh_state()  # the refusal comes before the next state
            assert jump.value.code in {"jump", "held"}

    asyncio.run(scenario())
