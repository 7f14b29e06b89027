"""The few-pose (scalar) IK path gives the batched path's results bit for bit, and the same errors."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from config.loader import load_cell
from robots.errors import VirtualRobotError
from robots.geometry.se3 import pose_inverse, pose_matrix
from robots.kinematics import opw_few_poses as few
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps
from robots.kinematics.opw_inverse_kinematics import (
    RX60_OPW,
    _solve_few,
    forward_kinematics_opw,
    opw_inverse_kinematics,
)

settings.register_profile("few", max_examples=150, deadline=None)
settings.load_profile("few")

CELL = load_cell("inspection")
ARM = ArmModel(CELL.robots[0], CELL.gripper)
T_TOOL_OBJECT = pose_inverse(np.asarray(object_grasps(CELL.object)))
Q_LOWER, Q_UPPER = ARM.q_lower, ARM.q_upper

R = TypeVar("R")


@contextmanager
def batched_only() -> Iterator[None]:
    """Every call takes the batched numpy path (the reference)."""
    saved = few.FEW_POSES_MAX
    few.FEW_POSES_MAX = 0
    try:
        yield
    finally:
        few.FEW_POSES_MAX = saved


def both(fn: Callable[[], R]) -> tuple[R, R]:
    """(fast path result, batched path result) of the same call."""
    fast = fn()
    with batched_only():
        return fast, fn()


def assert_same_opw(T: np.ndarray) -> None:
    fast, ref = both(lambda: opw_inverse_kinematics(T))
    np.testing.assert_array_equal(fast.valid, ref.valid)
    np.testing.assert_array_equal(fast.q, ref.q)  # NaN == NaN here, and exact bits elsewhere
    fast, ref = both(lambda: opw_inverse_kinematics(T, validate=False))
    np.testing.assert_array_equal(fast.valid, ref.valid)
    np.testing.assert_array_equal(fast.q, ref.q)


def assert_same_ik(T_world_object: np.ndarray, grasps: list[int], q_ref: np.ndarray) -> None:
    T_to = T_TOOL_OBJECT[grasps]
    for validate in (True, False):
        fast, ref = both(lambda v=validate: ARM.ik(T_world_object, T_to, q_ref, validate=v))  # type: ignore[misc]
        np.testing.assert_array_equal(fast.reachable, ref.reachable)
        np.testing.assert_array_equal(fast.branch, ref.branch)
        np.testing.assert_array_equal(fast.q, ref.q)
        assert fast.branch.dtype == ref.branch.dtype
        assert fast.reachable.dtype == ref.reachable.dtype
        all_fast, all_ref = both(lambda v=validate: ARM.ik_all(T_world_object, T_to, validate=v))  # type: ignore[misc]
        np.testing.assert_array_equal(all_fast.valid, all_ref.valid)
        np.testing.assert_array_equal(all_fast.q, all_ref.q)


angles = st.floats(-math.pi, math.pi)
wide_q = st.tuples(*[angles] * 6).map(np.array)
tiny = st.floats(-1e-6, 1e-6) | st.sampled_from([0.0, 1e-13, -1e-13, 1e-12, -1e-12, 1e-11])


@st.composite
def hard_q(draw: st.DrawFn) -> np.ndarray:
    """Joints anywhere, or with the wrist (q5), elbow (q3) near singular, or joints on their limits."""
    q = draw(wide_q)
    kind = draw(st.sampled_from(["any", "wrist", "elbow", "limits", "both"]))
    if kind in ("wrist", "both"):
        q[4] = draw(tiny) + draw(st.sampled_from([0.0, 0.0, math.pi]))
    if kind in ("elbow", "both"):
        q[2] = draw(tiny)
    if kind == "limits":
        for j in draw(st.sets(st.integers(0, 5), min_size=1)):
            q[j] = draw(st.sampled_from([Q_LOWER[j], Q_UPPER[j]])) + draw(st.sampled_from([0.0, 1e-13, -1e-13]))
    return q


@st.composite
def near_shoulder_pose(draw: st.DrawFn) -> np.ndarray:
    """T_base_flange whose wrist centre is at the 49 mm offset cylinder around axis 1 (the shoulder
    singularity, s ≈ 0), just inside or outside it."""
    q = draw(wide_q)
    T = forward_kinematics_opw(q)[0]
    alpha = draw(angles)
    radius = RX60_OPW.b * (1.0 + draw(tiny))
    centre = np.array([radius * math.cos(alpha), radius * math.sin(alpha), draw(st.floats(-0.3, 0.9))])
    T[:3, 3] = centre + RX60_OPW.c4 * T[:3, 2]
    return T


@given(hard_q(), st.floats(-0.5, 0.5), st.sampled_from([0, 0, 1, 2]))
@example(np.zeros(6), 0.0, 0)  # home: triply singular, every branch q = 0
def test_few_pose_opw_equals_batched_opw(q: np.ndarray, push: float, axis: int) -> None:
    T = forward_kinematics_opw(q)[0]
    T[axis, 3] += push * (axis != 0 or push > 0.2)  # reachable poses, and poses pushed out of reach
    assert_same_opw(T)
    assert_same_opw(np.stack([T, forward_kinematics_opw(q[::-1])[0]]))


@given(near_shoulder_pose())
def test_few_pose_opw_equals_batched_at_the_shoulder_singularity(T: np.ndarray) -> None:
    assert_same_opw(T)


@given(hard_q(), hard_q(), st.lists(st.integers(0, 5), min_size=1, max_size=6))
def test_few_pose_arm_ik_equals_batched_arm_ik(q: np.ndarray, q_ref: np.ndarray, grasps: list[int]) -> None:
    """Random reachable and unreachable object poses, near singularities and at the joint limits, for one
    to six grasps (the reach check's call) and a reference anywhere."""
    T_world_object = ARM.object_poses(np.clip(q, Q_LOWER, Q_UPPER)[None], T_TOOL_OBJECT[grasps[0]])[0]
    assert_same_ik(np.broadcast_to(T_world_object, (len(grasps), 4, 4)), grasps, q_ref)
    assert_same_ik(T_world_object[None], grasps[:1], q_ref)
    far = T_world_object.copy()
    far[2, 3] += 0.6
    assert_same_ik(far[None], grasps[:1], q_ref)


def test_the_fast_path_is_taken_for_a_few_poses_and_not_for_many() -> None:
    T = forward_kinematics_opw(np.array([0.3, -0.4, 1.0, 0.5, 0.8, -0.2]))
    assert _solve_few(T, RX60_OPW, True) is not None
    assert _solve_few(np.repeat(T, few.FEW_POSES_MAX + 1, axis=0), RX60_OPW, True) is None
    T_wo = ARM.object_poses(np.array([[0.3, -0.4, 1.0, 0.5, 0.8, -0.2]]), T_TOOL_OBJECT[0])
    assert ARM._ik_few_nearest(T_wo, T_TOOL_OBJECT[0], np.zeros(6), None, True) is not None


@pytest.mark.parametrize(
    ("q", "branch"),
    [
        # branch = wrist·4 + shoulder·2 + elbow; wrist centre x in the θ1 frame cx1 = c2·sin θ2 + c3·sin θ23
        ([0.3, 0.4, 1.0, 0.5, 0.8, -0.2], 0),  # cx1 > 0 (front), φ = θ3 ≥ 0, plain wrist (q5 ≥ 0)
        ([0.3, 1.2, -0.5, 0.5, 0.8, -0.2], 1),  # front, φ ≤ 0
        ([0.3, -0.4, -1.0, 0.5, 0.8, -0.2], 3),  # cx1 < 0 (behind), φ ≤ 0
        ([0.3, 0.4, 1.0, 0.5, -0.8, -0.2], 4),  # flipped wrist (q5 < 0)
        ([0.3, -0.4, -1.0, -0.5, -0.8, 0.2], 7),
    ],
)
def test_the_branch_nearest_the_reference_is_chosen(q: list[float], branch: int) -> None:
    """Regression of the branch choice: the reference's own pose gives the reference back, on its branch."""
    q_ref = np.array(q)
    T_wo = ARM.object_poses(q_ref[None], T_TOOL_OBJECT[2])
    fast, ref = both(lambda: ARM.ik(T_wo, T_TOOL_OBJECT[2], q_ref))
    assert int(fast.branch[0]) == int(ref.branch[0]) == branch
    np.testing.assert_array_equal(fast.q, ref.q)
    fast_opw, ref_opw = both(lambda: opw_branch(q_ref))
    assert fast_opw == ref_opw == (branch, True)
    sol = ARM.ik(T_wo, T_TOOL_OBJECT[2], q_ref)
    np.testing.assert_allclose(sol.q[0], q_ref, atol=1e-9)


def opw_branch(q_ref: np.ndarray) -> tuple[int, bool]:
    sol = opw_inverse_kinematics(forward_kinematics_opw(q_ref))
    d = np.where(sol.valid[0], np.nansum((sol.q[0] - q_ref) ** 2, axis=1), np.inf)
    return int(np.argmin(d)), bool(sol.valid[0].any())


def test_at_the_wrist_singularity_the_tie_goes_to_the_plain_wrist() -> None:
    """q5 = 0: both wrist halves are the same joints; the lowest branch index wins on both paths."""
    q = np.array([0.3, -0.4, 1.0, 0.7, 0.0, -0.2])
    T_wo = ARM.object_poses(q[None], T_TOOL_OBJECT[0])
    fast, ref = both(lambda: ARM.ik(T_wo, T_TOOL_OBJECT[0], q))
    assert fast.branch[0] == ref.branch[0] == 0
    np.testing.assert_array_equal(fast.q, ref.q)
    # θ4 := 0 there: the rotation is all in q6 (q4 + q6 = 0.5)
    assert fast.q[0, 3] == 0.0
    assert fast.q[0, 5] == pytest.approx(0.5, abs=1e-9)


def test_weights_change_the_choice_the_same_way() -> None:
    q = np.array([0.3, -0.4, 1.0, 0.5, 0.8, -0.2])
    T_wo = ARM.object_poses(q[None], T_TOOL_OBJECT[0])
    q_ref = q.copy()
    q_ref[2] = -1.0  # elbow reference on the other branch, wrist on this one
    for w in (None, [1, 1, 1, 1, 1, 1], [1, 1, 0, 1, 1, 1], [0, 0, 10, 0, 0, 0], [0] * 6):
        fast, ref = both(lambda w=w: ARM.ik(T_wo, T_TOOL_OBJECT[0], q_ref, weights=w))  # type: ignore[misc]
        assert fast.branch[0] == ref.branch[0]
        np.testing.assert_array_equal(fast.q, ref.q)


def _bad(mutate: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    T = ARM.object_poses(np.array([[0.3, -0.4, 1.0, 0.5, 0.8, -0.2]]), T_TOOL_OBJECT[0])
    return mutate(T.copy())


def _set(T: np.ndarray, index: tuple[int, ...], value: float) -> np.ndarray:
    T[index] = value
    return T


@pytest.mark.parametrize(
    "call",
    [
        lambda: ARM.ik(_bad(lambda T: _set(T, (0, 0, 0), math.nan)), T_TOOL_OBJECT[0], np.zeros(6)),
        lambda: ARM.ik(_bad(lambda T: _set(T, (0, 0, 1), 1e-6)), T_TOOL_OBJECT[0], np.zeros(6)),
        lambda: ARM.ik(_bad(lambda T: _set(T, (0, 3, 0), 5e-10)), T_TOOL_OBJECT[0], np.zeros(6)),
        lambda: ARM.ik(_bad(lambda T: T), T_TOOL_OBJECT[[0, 1]], np.zeros(6)),
        lambda: ARM.ik(_bad(lambda T: T), T_TOOL_OBJECT[0], np.zeros(5)),
        lambda: ARM.ik(_bad(lambda T: T), T_TOOL_OBJECT[0], np.full(6, math.inf)),
        lambda: ARM.ik(_bad(lambda T: T), T_TOOL_OBJECT[0], np.zeros((2, 6))),
        lambda: ARM.ik(_bad(lambda T: T), T_TOOL_OBJECT[0], np.zeros(6), weights=[1, 1, 1, 1, 1, -1]),
        lambda: opw_inverse_kinematics(_bad(lambda T: _set(T, (0, 3, 3), 1.0 + 1e-11))),
        lambda: opw_inverse_kinematics(_bad(lambda T: _set(T, (0, 1, 1), -T[0, 1, 1]))),
        lambda: opw_inverse_kinematics(np.eye(4)[:3]),
    ],
)
def test_bad_input_gives_the_same_error_on_both_paths(call: Callable[[], object]) -> None:
    with pytest.raises(VirtualRobotError) as fast:
        call()
    with batched_only(), pytest.raises(VirtualRobotError) as ref:
        call()
    assert type(fast.value) is type(ref.value)
    assert str(fast.value) == str(ref.value)


def test_a_bottom_row_off_by_5e10_passes_the_arm_check_but_not_the_solver_check_on_both_paths() -> None:
    """ArmModel accepts 1e-9 on the last row, the solver 1e-12: the fast path defers and raises the same."""
    T = _bad(lambda T: _set(T, (0, 3, 2), 5e-10))
    with pytest.raises(VirtualRobotError, match="bottom row") as fast:
        ARM.ik(T, T_TOOL_OBJECT[0], np.zeros(6))
    with batched_only(), pytest.raises(VirtualRobotError) as ref:
        ARM.ik(T, T_TOOL_OBJECT[0], np.zeros(6))
    assert str(fast.value) == str(ref.value)


def test_nan_pose_without_validation_is_unreachable_on_both_paths() -> None:
    T = _bad(lambda T: _set(T, (0, 0, 3), math.nan))
    fast, ref = both(lambda: ARM.ik(T, T_TOOL_OBJECT[0], np.zeros(6), validate=False))
    assert not fast.reachable[0]
    assert not ref.reachable[0]
    np.testing.assert_array_equal(fast.q, ref.q)


def test_a_pose_from_config_quaternions_is_solved_the_same() -> None:
    """The service's reach check: the operator target built from a position and a wxyz quaternion."""
    T = pose_matrix(np.array(CELL.object.initial_pose.position), np.array([1.0, 0, 0, 0]))
    q_ref = np.array(CELL.robots[0].home_q)
    assert_same_ik(np.broadcast_to(T, (6, 4, 4)), list(range(6)), q_ref)
    assert_same_ik(T[None], [3], q_ref)
