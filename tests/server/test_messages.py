"""The teleop protocol's validation: every bad input class is refused with a clear code."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from server.teleop.messages import (
    MAX_MESSAGE_BYTES,
    ErrorCode,
    Hello,
    PoseCommand,
    ProtocolError,
    TwistCommand,
    parse_client_message,
)

INVALID = ErrorCode.INVALID_MESSAGE


@pytest.mark.parametrize(
    ("text", "code"),
    [
        ("{nope", ErrorCode.MALFORMED_JSON),
        ("[1, 2]", ErrorCode.MALFORMED_JSON),
        ('{"type": "pose", "position": [NaN, 0, 1], "orientation": [1, 0, 0, 0]}', INVALID),
        ('{"type": "pose", "position": [1e999, 0, 1], "orientation": [1, 0, 0, 0]}', INVALID),
        ('{"type": "pose", "position": ["1", 0, 1], "orientation": [1, 0, 0, 0]}', INVALID),
        ('{"type": "pose", "position": [true, 0, 1], "orientation": [1, 0, 0, 0]}', INVALID),
        ('{"type": "pose", "position": [0, 1], "orientation": [1, 0, 0, 0]}', INVALID),
        ('{"type": "pose", "position": [0, 0, 1], "orientation": [0, 0, 0, 0]}', INVALID),
        ('{"type": "pose", "position": [0, 0, 1]}', INVALID),
        ('{"type": "twist", "linear": [0, 0, 0], "angular": [0, 0, 0], "frame": "tool"}', INVALID),
        ('{"type": "teleport"}', INVALID),
        ('{"type": "hello", "role": "admin"}', INVALID),
        ('{"type": "hello", "role": "operator", "token": 1234}', INVALID),
        ('{"type": "hold", "x": 1}', INVALID),
        (json.dumps({"type": "hold", "pad": "x" * MAX_MESSAGE_BYTES}), ErrorCode.TOO_LARGE),
    ],
)
def test_bad_messages_are_refused_with_a_code(text: str, code: ErrorCode) -> None:
    with pytest.raises(ProtocolError) as info:
        parse_client_message(text)
    assert info.value.code is code
    assert info.value.message
    assert info.value.to_message()["type"] == "error"


def test_good_messages_parse() -> None:
    assert isinstance(parse_client_message('{"type":"hello","role":"observer"}'), Hello)
    msg = parse_client_message('{"type":"twist","linear":[0.1,0,0],"angular":[0,0,0.2]}')
    assert isinstance(msg, TwistCommand)
    assert msg.linear == (0.1, 0.0, 0.0)


@given(st.lists(st.floats(-10, 10), min_size=4, max_size=4).filter(lambda q: math.hypot(*q) > 1e-3))
def test_pose_orientation_is_normalised(q: list[float]) -> None:
    msg = parse_client_message(json.dumps({"type": "pose", "position": [0, 0, 0], "orientation": q}))
    assert isinstance(msg, PoseCommand)
    assert math.isclose(math.hypot(*msg.orientation), 1.0, rel_tol=1e-12)
