"""The operator-speed scale (issue 11, item 5): the selection sets it, the target moves that fraction
of the operator's speed, the state message and the console show it."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from config.loader import load_cell
from console.controls import operator_speed_text
from robots.geometry.se3 import quat_angle_between
from server.simulation.simulated_session import SimulatedSession


def _turn(session: SimulatedSession, seconds: float, rate_rad_s: float) -> float:
    """Twist about z for ``seconds``; the target's rotation [rad]."""
    q0 = session.service.target.orientation_wxyz
    twist = json.dumps({"type": "twist", "linear": [0, 0, 0], "angular": [0, 0, rate_rad_s]})
    for _ in range(round(seconds / session.comm_period_s)):
        assert session.send(twist) == []
        session.step()
    return float(quat_angle_between(q0, session.service.target.orientation_wxyz))


def test_a_scale_below_one_slows_the_operator_and_is_in_the_state() -> None:
    with SimulatedSession(load_cell("inspection")) as session:
        assert session.state()["operator_speed_scale"] == 1.0
        full = _turn(session, 1.0, 0.2)
        assert full == pytest.approx(0.2, abs=0.01)
        # the selection's scale when no handover fits in time, applied where the service applies every result
        apply = session.service.apply_selection
        session.service.apply_selection = lambda result, **kw: apply(  # type: ignore[method-assign]
            dataclasses.replace(result, operator_speed_scale=0.5), **kw
        )
        session.service.target.speed_scale = 0.5
        half = _turn(session, 1.0, 0.2)
        assert half == pytest.approx(0.5 * full, abs=0.01)
        assert session.state()["operator_speed_scale"] == 0.5
        assert math.isfinite(session.state()["time"])


def test_the_console_shows_the_scale() -> None:
    assert operator_speed_text({"operator_speed_scale": 1.0}) == "**operator speed:** full"
    assert operator_speed_text({}) == "**operator speed:** full"
    assert "slowed to 40 %" in operator_speed_text({"operator_speed_scale": 0.4})
