"""Reliability campaign, the fast part: ≥ 10,000 generated operator messages through the service's own path
(parse, then ``handle_command``, as /ws/teleop does) → no crash (only :class:`ProtocolError`), and no refused
message changes anything (the target, its version, the hold).

Three sources: messages built from the protocol's models (every field's type read from the model, so a model
change changes the strategy), those with one field replaced by an arbitrary JSON value, and byte-level
mutations of valid messages (flips, insertions, deletions, truncations)."""

from __future__ import annotations

import json
import types
import typing
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from config.loader import load_cell
from server.teleop.messages import (
    ErrorCode,
    Hello,
    HoldCommand,
    PoseCommand,
    ProtocolError,
    ResumeCommand,
    TwistCommand,
    parse_client_message,
)
from server.virtual_robot_service import VirtualRobotService

MODELS: tuple[type[BaseModel], ...] = (Hello, PoseCommand, TwistCommand, HoldCommand, ResumeCommand)
COUNTS = {"model": 0, "field": 0, "bytes": 0}
"""Examples run per source (the last test checks the total)."""

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=10,
)


def _strategy(annotation: Any) -> st.SearchStrategy[Any]:
    """A strategy for one field, from its annotation in the model."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Literal:
        return st.sampled_from(args)
    if origin is typing.Annotated:
        return _strategy(args[0])
    if origin is tuple:
        return st.tuples(*(_strategy(a) for a in args)).map(list)
    if origin in (typing.Union, types.UnionType):
        return st.one_of(*(_strategy(a) for a in args))
    if annotation is float:
        # mostly plausible values (poses near the cube, twists under the caps), sometimes anything
        return st.floats(-0.6, 0.6) | st.floats(allow_nan=True, allow_infinity=True)
    if annotation is str:
        return st.sampled_from(["test-token", "wrong"]) | st.text(max_size=300)
    if annotation is type(None):
        return st.none()
    raise TypeError(f"no strategy for {annotation!r}")


def _message(model: type[BaseModel]) -> st.SearchStrategy[dict[str, Any]]:
    hints = typing.get_type_hints(model, include_extras=True)
    fields = {name: _strategy(hints[name]) for name in model.model_fields}
    return st.fixed_dictionaries(fields)


model_messages = st.one_of(*(_message(m) for m in MODELS))


@st.composite
def field_mutations(draw: st.DrawFn) -> dict[str, Any]:
    msg = dict(draw(model_messages))
    key = draw(st.sampled_from([*msg, "extra"]))
    msg[key] = draw(json_values)
    return msg


@st.composite
def byte_mutations(draw: st.DrawFn) -> bytes:
    data = bytearray(json.dumps(draw(model_messages), allow_nan=True).encode())
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "truncate"]))
        i = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "flip" and data:
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "insert":
            data.insert(i, draw(st.integers(0, 255)))
        elif op == "delete" and data:
            del data[i]
        elif op == "truncate":
            del data[i:]
    return bytes(data)


@pytest.fixture(scope="module")
def service() -> VirtualRobotService:
    svc = VirtualRobotService(load_cell("inspection"), token="test-token", selection_worker=False)
    svc.resume()  # not held: motion commands reach the target (a refused one must still change nothing)
    return svc


def _snapshot(svc: VirtualRobotService) -> tuple[Any, ...]:
    return (svc.target.version, svc.target.T_world_target.tobytes(), svc.held, svc.hold_reason)


def _feed(svc: VirtualRobotService, text: str | bytes) -> None:
    """The operator path of /ws/teleop: parse, refuse a second hello, apply; only ProtocolError may leave it."""
    before = _snapshot(svc)
    refused: ProtocolError | None = None
    try:
        msg = parse_client_message(text)
        if isinstance(msg, Hello):
            raise ProtocolError(ErrorCode.HELLO_REQUIRED, "hello only once")
        svc.handle_command(msg)
    except ProtocolError as e:
        refused = e
    if refused is not None:
        assert refused.message
        assert _snapshot(svc) == before, f"refused {text!r} ({refused.code}) changed the state"
        return
    if svc.held:  # an accepted hold: resume, so later motion commands are tried while not held
        svc.resume()
    # the target stays a rigid pose whatever was accepted
    T = svc.target.T_world_target
    assert np.all(np.isfinite(T))
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)


FAST = settings(max_examples=4000, deadline=None, suppress_health_check=list(HealthCheck), database=None)
pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # 1e308 norms: refused


@FAST
@given(model_messages)
def test_messages_built_from_the_models(service: VirtualRobotService, msg: dict[str, Any]) -> None:
    COUNTS["model"] += 1
    _feed(service, json.dumps(msg, allow_nan=True))


@settings(FAST, max_examples=3000)
@given(field_mutations())
def test_messages_with_a_field_replaced_by_any_json(service: VirtualRobotService, msg: dict[str, Any]) -> None:
    COUNTS["field"] += 1
    _feed(service, json.dumps(msg, allow_nan=True))


@settings(FAST, max_examples=3000)
@given(byte_mutations())
def test_byte_level_mutations_of_valid_messages(service: VirtualRobotService, data: bytes) -> None:
    COUNTS["bytes"] += 1
    _feed(service, data)


def test_at_least_ten_thousand_messages_were_tried() -> None:
    if 0 in COUNTS.values():
        pytest.skip("run with the three campaign tests above")
    assert sum(COUNTS.values()) >= 10_000, COUNTS
