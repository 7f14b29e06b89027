"""The service on simulated time: operator messages as the WebSocket handles them, ticks on an injected clock."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator

import numpy as np
import pytest

from config.loader import load_cell
from robots.geometry.se3 import quat_angle_between
from server.simulation.simulated_session import SimulatedSession, with_method_overrides


@pytest.fixture(scope="module")
def session() -> Iterator[SimulatedSession]:
    s = SimulatedSession(load_cell("inspection"))
    yield s
    s.close()


def _twist(wz: float) -> str:
    return json.dumps({"type": "twist", "linear": [0, 0, 0], "angular": [0, 0, wz]})


def test_a_twist_turns_the_object_on_simulated_time(session: SimulatedSession) -> None:
    q0 = np.asarray(session.state()["object"]["orientation"])
    t0 = session.now_s
    states = []
    for _ in range(round(2.0 / session.comm_period_s)):  # 2 s at 0.25 rad/s, one twist per T_c (deadman)
        assert session.send(_twist(0.25)) == []
        if (s := session.step()) is not None:
            states.append(s)
    assert session.now_s - t0 == pytest.approx(2.0, abs=session.comm_period_s)
    # one state per selection period, stamped with the simulated time
    assert len(states) == pytest.approx(2.0 / session.selection_period_s, abs=1)
    assert states[-1]["time"] == pytest.approx(session.now_s, abs=session.selection_period_s)
    q1 = np.asarray(session.state()["object"]["orientation"])
    assert float(quat_angle_between(q0, q1)) == pytest.approx(0.5, abs=0.03)
    assert not session.state()["held"]


def test_bad_messages_get_the_clients_error_and_change_nothing(session: SimulatedSession) -> None:
    session.run_for(0.3)  # the last twist expires (deadman)
    before = session.state()["target"]
    for text, code in (
        ("{not json", "malformed_json"),
        ('{"type": "twist", "linear": [0, 0], "angular": [0, 0, 0]}', "invalid_message"),
        (_twist(50.0), "too_fast"),
        ('{"type": "hello", "role": "operator"}', "hello_required"),
    ):
        (reply,) = session.send(text)
        assert reply["type"] == "error"
        assert reply["code"] == code
    session.step()
    assert session.state()["target"] == before


def test_hold_from_the_operator_freezes_and_refuses_motion_until_resume(session: SimulatedSession) -> None:
    assert session.send('{"type": "hold"}') == []
    session.run_for(0.3)
    assert session.state()["held"]
    assert session.state()["reason"] == "operator hold"
    (reply,) = session.send(_twist(0.1))
    assert reply["code"] == "held"
    assert session.send('{"type": "resume"}') == []
    session.step()
    assert not session.state()["held"]


def test_the_service_and_its_arms_read_the_injected_clock(session: SimulatedSession) -> None:
    svc = session.service
    assert svc.clock is session.clock
    for backend in session.backends.values():
        assert backend.clock is session.clock
        fb = backend.feedback()
        assert fb is not None
        assert fb.time_s == session.clock()  # published this tick, on simulated time


def test_a_demo_is_the_operator_and_the_session_an_observer() -> None:
    with SimulatedSession(load_cell("inspection"), demo="inspection") as s:
        s.run_for(1.0)
        assert s.demo is not None
        assert s.demo.t > 0.5
        (reply,) = s.send(_twist(0.1))
        assert reply["code"] == "read_only"
        yaw = 2.0 * math.atan2(s.state()["object"]["orientation"][3], s.state()["object"]["orientation"][0])
        assert yaw > 0.1


def test_method_overrides_are_validated_like_the_cell_file() -> None:
    cell = load_cell("inspection")
    k = cell.method.selection.hysteresis_k
    assert with_method_overrides(cell, {"selection": {"hysteresis_k": k + 1.0}}).method.selection.hysteresis_k == (
        k + 1.0
    )
    with pytest.raises(ValueError, match="no_such"):
        with_method_overrides(cell, {"selection": {"no_such": 1}})
