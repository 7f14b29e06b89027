"""The extrapolation behind the look-ahead: exact for turns, carries and orbits (either orientation mode)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robots.errors import InvalidInputError
from robots.geometry.se3 import pose_matrix, quat_exp
from robots.prediction.motion_extrapolation import extrapolate_motion

TIMES = np.arange(6) * 0.144  # the predictor's k = 5 means, T_s apart


def _pose(p, rotvec) -> np.ndarray:
    return pose_matrix(np.asarray(p, dtype=float), quat_exp(np.asarray(rotvec, dtype=float)))


def _extrapolate(motion, ahead):
    T = np.stack([motion(t) for t in TIMES])
    return extrapolate_motion(T[:, :3, 3], T[:, :3, :3], TIMES, ahead)


def _check(motion, ahead=(1.0, 3.0, 6.0)) -> None:
    for t, T in zip(ahead, _extrapolate(motion, np.asarray(ahead)), strict=True):
        np.testing.assert_allclose(T, motion(t), atol=1e-9)


def test_a_turn_in_place_stays_in_place() -> None:
    _check(lambda t: _pose([0.0, 0.0, 0.45], [0.0, 0.0, 0.25 * t]))


def test_a_straight_carry_goes_on_straight() -> None:
    _check(lambda t: _pose([0.1 * t, -0.05 * t, 0.45], [0.0, 0.0, 0.3]))


@pytest.mark.parametrize("turning", [False, True])
def test_an_orbit_stays_on_its_circle_whether_or_not_the_orientation_turns_with_it(turning: bool) -> None:
    c, r, omega = np.array([0.3, 0.0, 0.4]), 0.15, 0.3  # a pipe along x at c, the object orbiting it

    def orbit(t: float) -> np.ndarray:
        a = omega * t
        return _pose(c + r * np.array([0.0, math.cos(a), math.sin(a)]), [a if turning else 0.0, 0.0, 0.0])

    _check(orbit, ahead=(1.0, 3.0, 6.0, 12.0))


def test_bad_input_is_refused() -> None:
    P, R = np.zeros((3, 3)), np.repeat(np.eye(3)[None], 3, axis=0)
    with pytest.raises(InvalidInputError):
        extrapolate_motion(P, R, np.array([0.0, 0.1, 0.1]), [1.0])  # times not increasing
    with pytest.raises(InvalidInputError):
        extrapolate_motion(P, R, np.array([0.0, 0.1, 0.2]), [math.nan])
