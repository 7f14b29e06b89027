"""flange_targets_kernel against the numpy product it replaced (the reference), and ik_arms_indexed against
ik_arms on the broadcast rows."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from config.loader import load_cell
from robots.geometry.se3 import pose_inverse, pose_matrix, quat_exp
from robots.kinematics.arm_model import ArmModel, ik_arms, ik_arms_indexed
from robots.kinematics.cube_grasps import object_grasps
from robots.kinematics.flange_targets import flange_targets_kernel

CELL = load_cell("inspection")
ARMS = [ArmModel(r, CELL.gripper) for r in CELL.robots]
T_TOOL_OBJECT = pose_inverse(object_grasps(CELL.object))  # (6, 4, 4)


def _poses(rng: np.random.Generator, n: int) -> np.ndarray:
    return pose_matrix(
        np.array([0.0, 0.0, 0.45]) + rng.normal(scale=0.08, size=(n, 3)),
        quat_exp(rng.normal(scale=0.6, size=(n, 3))),
    )


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 40), m=st.integers(1, 5), g=st.integers(1, 6))
def test_kernel_equals_the_numpy_product_row_by_row(seed: int, n: int, m: int, g: int) -> None:
    rng = np.random.default_rng(seed)
    T_bw = _poses(rng, 2)
    T_wo = _poses(rng, m)
    T_of = _poses(rng, g)
    bi = rng.integers(0, 2, size=n)
    oi = rng.integers(0, m, size=n)
    gi = rng.integers(0, g, size=n)
    out = np.empty((n, 4, 4))
    flange_targets_kernel(T_bw, bi, T_wo, oi, T_of, gi, out)
    reference = T_bw[bi] @ T_wo[oi] @ T_of[gi]  # the numpy composition ik_arms used before the kernel
    np.testing.assert_allclose(out, reference, rtol=0.0, atol=1e-14)


def test_indexed_ik_equals_the_ik_of_the_broadcast_rows() -> None:
    rng = np.random.default_rng(3)
    T_wo = [_poses(rng, 7), _poses(rng, 4)]
    idx_o = [rng.integers(0, 7, size=50), rng.integers(0, 4, size=9)]
    idx_g = [rng.integers(0, 6, size=50), rng.integers(0, 6, size=9)]
    q_ref = [a.q_lower * 0.1 for a in ARMS]
    indexed = ik_arms_indexed(ARMS, T_wo, idx_o, [T_TOOL_OBJECT] * 2, idx_g, q_ref)
    T_rows = [T[i] for T, i in zip(T_wo, idx_o, strict=True)]
    rows = ik_arms(ARMS, T_rows, [T_TOOL_OBJECT[i] for i in idx_g], q_ref)
    for a, b in zip(indexed, rows, strict=True):
        np.testing.assert_array_equal(a.reachable, b.reachable)
        np.testing.assert_array_equal(a.branch, b.branch)
        np.testing.assert_array_equal(a.q, b.q)
    assert any(s.reachable.any() for s in indexed)
    assert not all(s.reachable.all() for s in indexed)


def test_flange_targets_put_the_object_where_asked() -> None:
    rng = np.random.default_rng(5)
    T = _poses(rng, 5)
    arm = ARMS[0]
    T_bf = arm.flange_targets(T, T_TOOL_OBJECT[:5])
    T_world_object = arm.T_world_base @ T_bf @ arm.T_flange_tool @ T_TOOL_OBJECT[:5]
    np.testing.assert_allclose(T_world_object, T, atol=1e-12)
