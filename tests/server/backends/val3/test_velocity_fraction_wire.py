"""The velocity fraction survives the float32 wire without exceeding f_max (no joint above v_max)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from server.backends.val3.rx60_controller import RX60_NOMINAL_SPEED_RAD_S
from server.backends.val3.simple_message import CommType, JointTrajPt, decode_frame, encode, joints_from_q
from server.backends.val3.velocity_fraction import velocity_fraction

V_NOM = np.asarray(RX60_NOMINAL_SPEED_RAD_S)


@given(
    dq=st.lists(st.floats(-0.5, 0.5), min_size=6, max_size=6),
    f_max=st.floats(0.02, 1.0),
)
def test_the_fraction_on_the_wire_never_exceeds_f_max(dq: list[float], f_max: float) -> None:
    speed = velocity_fraction(np.zeros(6), np.asarray(dq), v_nominal_rad_s=V_NOM, period_s=0.018, f_max=f_max)
    msg = JointTrajPt(
        seq=1, joints=joints_from_q(np.asarray(dq)), velocity=speed.velocity, comm_type=CommType.SERVICE_REQUEST
    )
    wire = decode_frame(encode(msg)[4:])  # after the length prefix
    assert isinstance(wire, JointTrajPt)
    assert 0.0 < wire.velocity <= f_max
    assert abs(wire.velocity - speed.velocity) <= 1e-7 * speed.velocity


def test_the_measured_case_rounds_down() -> None:
    # v_max a hair under v_nom: float32(f_max) rounds up above f_max (seen on the pipe cell, seq 461)
    f_max = 0.9999930220480842
    big = V_NOM * 0.018 * 2.0  # clamped at f_max
    speed = velocity_fraction(np.zeros(6), big, v_nominal_rad_s=V_NOM, period_s=0.018, f_max=f_max)
    assert float(np.float32(f_max)) > f_max
    assert speed.velocity <= f_max
