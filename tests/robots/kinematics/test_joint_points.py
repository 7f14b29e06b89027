"""SerialChain.points_on_joints (the compiled kernel) against pinocchio's joint placements, point by point."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from config.schema import GripperConfig, Pose, RobotConfig
from robots.kinematics.arm_model import ArmModel

ARM = ArmModel(
    RobotConfig(id="R1", base=Pose(position=(0.1, 0.9, 0.05), orientation=(0.9238795, 0.0, 0.0, 0.3826834))),
    GripperConfig(),
)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 5),
    joints=st.lists(st.integers(-1, 5), min_size=1, max_size=8),
    e=st.integers(1, 3),
)
def test_points_follow_pinocchio_joint_placements(seed: int, n: int, joints: list[int], e: int) -> None:
    rng = np.random.default_rng(seed)
    Q = rng.uniform(ARM.q_lower, ARM.q_upper, (n, 6))
    local = rng.uniform(-0.5, 0.5, (len(joints), e, 3))
    chain = ARM._chain
    got = chain.points_on_joints(chain.forward(Q), np.array(joints), local)
    assert got.shape == (n, len(joints), e, 3)
    data = ARM.model.createData()
    for s, q in enumerate(Q):
        pin.forwardKinematics(ARM.model, data, q)
        for r, j in enumerate(joints):
            for k in range(e):
                expected = local[r, k] if j < 0 else data.oMi[j + 1].act(local[r, k])  # −1: the world
                np.testing.assert_allclose(got[s, r, k], expected, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(
    q=arrays(np.float64, (6,), elements=st.floats(-1.5, 1.5)), width=st.floats(0.0, GripperConfig().jaw_opening)
)
def test_capsule_segments_are_the_placed_collision_objects(q: np.ndarray, width: float) -> None:
    """Every capsule (links, fixed base, gripper at any jaw width) centred on pinocchio's placed object."""
    S = ARM.capsule_segments(q[None], jaw_width=width)[0]
    gdata = pin.GeometryData(ARM.collision_model)
    pin.updateGeometryPlacements(ARM.model, ARM.model.createData(), ARM.collision_model, gdata, q)
    fingers = [k for k, c in enumerate(ARM.capsules) if c.name.startswith("gripper_finger")]
    for k, spec in enumerate(ARM.capsules):
        oMg = gdata.oMg[k].homogeneous
        axis = S[k, 1] - S[k, 0]
        assert np.linalg.norm(axis) == pytest.approx(2 * spec.half_length, abs=1e-12)
        if k not in fingers:  # the collision model holds the fingers at the open width
            np.testing.assert_allclose(S[k].mean(axis=0), oMg[:3, 3], atol=1e-12)
        elif spec.half_length > 0:
            assert abs(axis @ oMg[:3, 2]) == pytest.approx(2 * spec.half_length, abs=1e-12)


def test_bad_joint_indices_are_refused() -> None:
    frames = ARM._chain.forward(np.zeros((1, 6)))
    with pytest.raises(ValueError, match="joint indices"):
        ARM._chain.points_on_joints(frames, np.array([6]), np.zeros((1, 2, 3)))
    with pytest.raises(ValueError, match=r"\(k, e, 3\)"):
        ARM._chain.points_on_joints(frames, np.array([0, 1]), np.zeros((1, 2, 3)))
