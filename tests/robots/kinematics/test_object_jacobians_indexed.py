"""ArmModel.object_jacobians_indexed: the object Jacobians of a few grasps picked per sample, checked."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.errors import InvalidInputError
from robots.geometry.se3 import pose_inverse
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import cube_grasps
from tests.robots.kinematics.test_arm_model import make_arm, random_q


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return make_arm(position=(0.1, -0.2, 0.05), orientation=(0.9659258, 0.0, 0.0, 0.2588190))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(0, 40))
def test_indexed_equals_per_sample_poses(arm: ArmModel, seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    T_to = pose_inverse(cube_grasps(0.05))  # (6, 4, 4) T_tool_object per face
    index = rng.integers(0, 6, size=n)
    frames = arm.chain_frames(random_q(arm, rng, n))
    got = arm.object_jacobians_indexed(frames, T_to, index)
    np.testing.assert_array_equal(got, arm.object_jacobians_at(frames, T_to[index]))
    for s in range(min(n, 3)):  # and the single-pose route of the same method
        one = arm.object_jacobians_at(frames, T_to[index[s]])[s]
        np.testing.assert_array_equal(got[s], one)


def test_bad_index_or_pose_is_refused(arm: ArmModel) -> None:
    T_to = pose_inverse(cube_grasps(0.05))
    frames = arm.chain_frames(np.zeros((3, 6)))
    with pytest.raises(InvalidInputError):
        arm.object_jacobians_indexed(frames, T_to, np.array([0, 6, 1]))
    with pytest.raises(InvalidInputError):
        arm.object_jacobians_indexed(frames, T_to, np.array([0, 1]))
    with pytest.raises(InvalidInputError):
        arm.object_jacobians_indexed(frames, T_to, np.array([0.0, 1.0, 2.0]))
    bad = T_to.copy()
    bad[2, 0, 0] = 2.0
    with pytest.raises(InvalidInputError):
        arm.object_jacobians_indexed(frames, bad, np.array([0, 1, 2]))
