"""simple_message codec: golden bytes from the layout table (struct.pack by hand), round trips, bad frames."""

from __future__ import annotations

import asyncio
import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from server.backends.val3 import simple_message as sm

# The layout table of controller-protocol.md, written out independently of the codec:
# PREFIX int32 length | HEADER int32 msg_type, comm_type, reply_code | BODY, little-endian.
JOINTS = (0.5, -1.25, 2.0, -3.0, 0.125, 4.5, 0.0, 0.0, 0.0, 0.0)  # exactly representable in float32


def test_joint_position_golden_bytes() -> None:
    golden = struct.pack("<i", 56) + struct.pack("<iii", 10, 1, 0) + struct.pack("<i", 7)
    golden += b"".join(struct.pack("<f", j) for j in JOINTS)
    assert len(golden) == 60
    msg = sm.JointPosition(seq=7, joints=JOINTS)
    assert sm.encode(msg) == golden
    assert sm.FrameDecoder().feed(golden) == [msg]


def test_joint_traj_pt_request_golden_bytes() -> None:
    golden = struct.pack("<i", 64) + struct.pack("<iii", 11, 2, 0) + struct.pack("<i", 42)
    golden += b"".join(struct.pack("<f", j) for j in JOINTS)
    golden += struct.pack("<f", 0.25) + struct.pack("<f", 0.015625)
    assert len(golden) == 68
    msg = sm.JointTrajPt(seq=42, joints=JOINTS, velocity=0.25, duration=0.015625)
    assert sm.encode(msg) == golden
    assert sm.FrameDecoder().feed(golden) == [msg]


def test_stop_reply_golden_bytes() -> None:
    # The controller's answer to STOP: msg_type 11, SERVICE_REPLY 3, SUCCESS 1, seq −4 echoed, rest zero.
    golden = struct.pack("<iiii", 64, 11, 3, 1) + struct.pack("<i", -4) + b"\x00" * 48
    msg = sm.JointTrajPt(seq=-4, comm_type=sm.CommType.SERVICE_REPLY, reply_code=sm.ReplyCode.SUCCESS)
    assert sm.encode(msg) == golden
    assert sm.FrameDecoder().feed(golden) == [msg]


def test_status_golden_bytes() -> None:
    # drives_powered 1, e_stopped 0, error_code 17, in_error 0, in_motion 1, mode AUTO 2, motion_possible 1
    golden = struct.pack("<iiii", 40, 13, 1, 0) + struct.pack("<7i", 1, 0, 17, 0, 1, 2, 1)
    assert len(golden) == 44
    msg = sm.Status(
        drives_powered=sm.TriState.TRUE,
        e_stopped=sm.TriState.FALSE,
        error_code=17,
        in_error=sm.TriState.FALSE,
        in_motion=sm.TriState.TRUE,
        mode=sm.RobotMode.AUTO,
        motion_possible=sm.TriState.TRUE,
    )
    assert sm.encode(msg) == golden
    assert sm.FrameDecoder().feed(golden) == [msg]


# ----------------------------------------------------------------------------------------------------------
# round trips

f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
joints10 = st.tuples(*[f32] * 10)
int32 = st.integers(-(2**31), 2**31 - 1)
tri = st.sampled_from(list(sm.TriState))
comm = st.sampled_from(list(sm.CommType))
reply = st.sampled_from(list(sm.ReplyCode))

messages = st.one_of(
    st.builds(sm.JointPosition, seq=int32, joints=joints10, comm_type=comm, reply_code=reply),
    st.builds(
        sm.JointTrajPt,
        seq=int32,
        joints=joints10,
        velocity=f32,
        duration=f32,
        comm_type=comm,
        reply_code=reply,
    ),
    st.builds(
        sm.Status,
        drives_powered=tri,
        e_stopped=tri,
        error_code=int32,
        in_error=tri,
        in_motion=tri,
        mode=st.sampled_from(list(sm.RobotMode)),
        motion_possible=tri,
        comm_type=comm,
        reply_code=reply,
    ),
)


@given(st.lists(messages, min_size=1, max_size=8), st.integers(1, 70))
def test_round_trip_through_any_chunking(msgs: list[sm.Message], chunk: int) -> None:
    wire = b"".join(sm.encode(m) for m in msgs)
    decoder = sm.FrameDecoder()
    out: list[sm.Message] = []
    for i in range(0, len(wire), chunk):
        out += decoder.feed(wire[i : i + chunk])
    assert out == msgs
    assert decoder.pending_bytes == 0
    decoder.close()


@given(messages)
def test_read_message_round_trip(msg: sm.Message) -> None:
    async def go() -> sm.Message:
        reader = asyncio.StreamReader()
        reader.feed_data(sm.encode(msg))
        reader.feed_eof()
        return await sm.read_message(reader)

    assert asyncio.run(go()) == msg


def test_encode_pads_six_joints() -> None:
    msg = sm.JointTrajPt(seq=0, joints=sm.joints_from_q([1, 2, 3, 4, 5, 6]), velocity=1.0)
    decoded = sm.FrameDecoder().feed(sm.encode(msg))[0]
    assert isinstance(decoded, sm.JointTrajPt)
    assert decoded.joints == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 0.0, 0.0, 0.0, 0.0)


def test_encode_refuses_non_finite_and_wrong_joint_count() -> None:
    with pytest.raises(ValueError, match="not finite"):
        sm.encode(sm.JointTrajPt(joints=(math.nan,) + (0.0,) * 9, velocity=1.0))
    with pytest.raises(ValueError, match="10 values"):
        sm.encode(sm.JointPosition(joints=(0.0,) * 6))


# ----------------------------------------------------------------------------------------------------------
# malformed frames: each class raises its own error, and the decoder stays poisoned


def _frame(length: int, msg_type: int, comm_type: int, reply_code: int, body: bytes) -> bytes:
    return struct.pack("<iiii", length, msg_type, comm_type, reply_code) + body


GOOD_JP_BODY = struct.pack("<i10f", 1, *JOINTS)

MALFORMED: list[tuple[str, bytes, type[sm.SimpleMessageError]]] = [
    ("length below header", struct.pack("<i", 8) + b"\x00" * 8, sm.BadLengthError),
    ("negative length", struct.pack("<i", -1), sm.BadLengthError),
    ("huge length", struct.pack("<i", 2**31 - 1), sm.BadLengthError),
    ("length wrong for type", _frame(60, 10, 1, 0, GOOD_JP_BODY + b"\x00" * 4), sm.BadLengthError),
    ("unknown msg_type", _frame(56, 99, 1, 0, GOOD_JP_BODY), sm.UnknownMessageTypeError),
    ("unsupported PING", _frame(12, 1, 2, 0, b""), sm.UnknownMessageTypeError),
    ("JOINT_TRAJ_PT_FULL", _frame(12, 14, 2, 0, b""), sm.UnknownMessageTypeError),
    ("bad comm_type", _frame(56, 10, 7, 0, GOOD_JP_BODY), sm.BadCommTypeError),
    ("bad reply_code", _frame(56, 10, 1, 5, GOOD_JP_BODY), sm.BadReplyCodeError),
    ("nan joint", _frame(56, 10, 1, 0, struct.pack("<i10f", 1, math.nan, *JOINTS[1:])), sm.BadFieldError),
    ("inf velocity", _frame(64, 11, 2, 0, struct.pack("<i12f", 1, *JOINTS, math.inf, 0)), sm.BadFieldError),
    ("tri-state 3", _frame(40, 13, 1, 0, struct.pack("<7i", 3, 0, 0, 0, 0, 2, 1)), sm.BadFieldError),
    ("mode 7", _frame(40, 13, 1, 0, struct.pack("<7i", 1, 0, 0, 0, 0, 7, 1)), sm.BadFieldError),
]


@pytest.mark.parametrize(("name", "wire", "error"), MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_frames_raise_and_poison(name: str, wire: bytes, error: type[Exception]) -> None:
    good = sm.encode(sm.JointPosition(seq=3, joints=JOINTS))
    decoder = sm.FrameDecoder()
    assert decoder.feed(good) == [sm.JointPosition(seq=3, joints=JOINTS)]
    with pytest.raises(error):
        decoder.feed(wire + good)
    with pytest.raises(sm.DecoderPoisonedError):
        decoder.feed(good)


@pytest.mark.parametrize(("name", "wire", "error"), MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_frames_from_a_stream(name: str, wire: bytes, error: type[Exception]) -> None:
    async def go() -> None:
        reader = asyncio.StreamReader()
        reader.feed_data(wire + b"\x00" * 64)  # enough bytes that no malformed frame ends as a short read
        reader.feed_eof()
        await sm.read_message(reader)

    with pytest.raises(error):
        asyncio.run(go())


def test_bad_length_fails_before_waiting_for_the_frame() -> None:
    decoder = sm.FrameDecoder()
    with pytest.raises(sm.BadLengthError):
        decoder.feed(struct.pack("<i", 100_000))  # nothing else arrived yet


def test_unknown_type_fails_on_the_header_alone() -> None:
    with pytest.raises(sm.UnknownMessageTypeError):
        sm.FrameDecoder().feed(struct.pack("<iiii", 56, 99, 1, 0))


@pytest.mark.parametrize("cut", [1, 3, 4, 10, 59])
def test_short_read(cut: int) -> None:
    wire = sm.encode(sm.JointPosition(seq=1, joints=JOINTS))[:cut]

    async def go() -> None:
        reader = asyncio.StreamReader()
        reader.feed_data(wire)
        reader.feed_eof()
        await sm.read_message(reader)

    with pytest.raises(sm.ShortReadError):
        asyncio.run(go())
    decoder = sm.FrameDecoder()
    assert decoder.feed(wire) == []
    with pytest.raises(sm.ShortReadError):
        decoder.close()


def test_clean_end_of_stream() -> None:
    async def go() -> None:
        reader = asyncio.StreamReader()
        reader.feed_eof()
        await sm.read_message(reader)

    with pytest.raises(sm.ConnectionClosedError):
        asyncio.run(go())
