"""ArmModel.ik / ik_all of one and a few poses (the command tick's and the reach check's calls): the branch
chosen, the wrist singularity's tie, and bad input refused with the same errors the numpy checks give (the
kernel pre-check only passes inputs that clearly pass; numpy decides and raises for the rest)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from config.loader import load_cell
from robots.errors import InvalidInputError, VirtualRobotError
from robots.geometry.se3 import pose_inverse
from robots.kinematics.arm_model import RIGID_TOL, ArmModel, rigid_poses
from robots.kinematics.cube_grasps import object_grasps
from robots.kinematics.kinematics_errors import InvalidJointInputError, InvalidPoseError
from robots.kinematics.opw_inverse_kinematics import _as_pose_batch, opw_inverse_kinematics

CELL = load_cell("inspection")
ARM = ArmModel(CELL.robots[0], CELL.gripper)
T_TOOL_OBJECT = pose_inverse(np.asarray(object_grasps(CELL.object)))
Q = np.array([0.3, -0.4, 1.0, 0.5, 0.8, -0.2])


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
@pytest.mark.parametrize("validate", [True, False])
def test_the_reference_pose_gives_the_reference_back_on_its_branch(
    q: list[float], branch: int, validate: bool
) -> None:
    q_ref = np.array(q)
    T_wo = ARM.object_poses(q_ref[None], T_TOOL_OBJECT[2])
    sol = ARM.ik(T_wo, T_TOOL_OBJECT[2], q_ref, validate=validate)
    assert int(sol.branch[0]) == branch
    assert sol.branch.dtype == np.int64
    np.testing.assert_allclose(sol.q[0], q_ref, atol=1e-9)


def test_at_the_wrist_singularity_the_tie_goes_to_the_plain_wrist() -> None:
    """q5 = 0: both wrist halves are the same joints; the lowest branch index wins; θ4 := 0 there, the
    rotation all in q6 (q4 + q6 = 0.5)."""
    q = np.array([0.3, -0.4, 1.0, 0.7, 0.0, -0.2])
    T_wo = ARM.object_poses(q[None], T_TOOL_OBJECT[0])
    sol = ARM.ik(T_wo, T_TOOL_OBJECT[0], q)
    assert sol.branch[0] == 0
    assert sol.q[0, 3] == 0.0
    assert sol.q[0, 5] == pytest.approx(0.5, abs=1e-9)


def test_weights_decide_between_the_elbow_branches() -> None:
    T_wo = ARM.object_poses(Q[None], T_TOOL_OBJECT[0])
    q_ref = Q.copy()
    q_ref[2] = -1.0  # elbow reference on the other branch, the rest on this one
    own = ARM.ik(T_wo, T_TOOL_OBJECT[0], q_ref, weights=[1, 1, 0, 1, 1, 1])
    np.testing.assert_allclose(own.q[0], Q, atol=1e-9)
    elbow = ARM.ik(T_wo, T_TOOL_OBJECT[0], q_ref, weights=[0, 0, 10, 0, 0, 0])
    assert elbow.branch[0] != own.branch[0]
    assert elbow.q[0, 2] < 0.0


def test_a_few_poses_and_one_pose_give_the_same_rows() -> None:
    T_wo = ARM.object_poses(np.stack([Q, Q[::-1]]), T_TOOL_OBJECT[1])
    many = ARM.ik_all(T_wo, T_TOOL_OBJECT[1])
    for i in range(2):
        one = ARM.ik_all(T_wo[i], T_TOOL_OBJECT[1])
        np.testing.assert_array_equal(one.valid[0], many.valid[i])
        np.testing.assert_array_equal(one.q[0], many.q[i])


def _bad(index: tuple[int, ...] | None = None, value: float = 0.0, *, flip: bool = False) -> np.ndarray:
    """The object pose (1, 4, 4) of Q with T[index] = value (or entry (0, 1, 1) negated)."""
    T = ARM.object_poses(Q[None], T_TOOL_OBJECT[0])
    if index is not None:
        T[index] = value
    if flip:
        T[0, 1, 1] = -T[0, 1, 1]
    return T


G0 = T_TOOL_OBJECT[0]


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: ARM.ik(_bad((0, 0, 0), math.nan), G0, Q), InvalidInputError, "finite"),
        (lambda: ARM.ik(_bad((0, 0, 1), 1e-6), G0, Q), InvalidInputError, "rigid"),
        (lambda: ARM.ik(_bad((0, 3, 0), 2e-9), G0, Q), InvalidInputError, "rigid"),
        (lambda: ARM.ik(_bad(), T_TOOL_OBJECT[[0, 1]], Q), InvalidInputError, "expected 1 poses"),
        (lambda: ARM.ik(_bad(), np.diag([2.0, 1, 1, 1]), Q), InvalidInputError, "rigid"),
        (lambda: ARM.ik(_bad(), G0, np.zeros(5)), InvalidJointInputError, "shape"),
        (lambda: ARM.ik(_bad(), G0, np.full(6, math.inf)), InvalidJointInputError, "finite"),
        (lambda: ARM.ik(_bad(), G0, np.zeros((2, 6))), InvalidJointInputError, "q_ref"),
        (lambda: ARM.ik(_bad(), G0, Q, weights=[1, 1, 1, 1, 1, -1]), InvalidJointInputError, "weights"),
        (lambda: ARM.ik(_bad(), G0, Q, weights=["a"] * 6), InvalidJointInputError, "weights"),
        (lambda: ARM.ik(_bad(), G0, np.full(6, math.nan), weights=["a"] * 6), InvalidJointInputError, "weights"),
        # the arm accepts 1e-9 on the last row, the solver 1e-12: the composed flange pose is refused
        (lambda: ARM.ik(_bad((0, 3, 2), 5e-10), G0, Q), InvalidPoseError, "bottom row"),
        (lambda: opw_inverse_kinematics(_bad((0, 3, 3), 1.0 + 1e-11)), InvalidPoseError, "bottom row"),
        (lambda: opw_inverse_kinematics(_bad(flip=True)), InvalidPoseError, "orthonormal"),
        (lambda: opw_inverse_kinematics(np.eye(4)[:3]), InvalidPoseError, "shape"),
    ],
)
def test_bad_input_is_refused_with_a_clear_error(call: Callable[[], object], error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        call()


@pytest.mark.parametrize("scale", [0.4, 0.6, 0.9, 1.1, 2.0])
def test_the_fast_checks_accept_exactly_what_the_numpy_checks_accept(scale: float) -> None:
    """A rotation skewed to `scale` × the tolerance around the kernel pre-check's margin (half the
    tolerance): ArmModel.ik and the solver accept or refuse as rigid_poses and _as_pose_batch do."""
    T = ARM.object_poses(Q[None], T_TOOL_OBJECT[0])[0]
    T_arm = T.copy()
    T_arm[0, 1] += scale * RIGID_TOL
    try:
        rigid_poses(T_arm, "T_world_object")
        numpy_ok = True
    except InvalidInputError:
        numpy_ok = False
    try:
        ARM.ik(T_arm, T_TOOL_OBJECT[0], Q)
        ik_ok = True
    except VirtualRobotError:
        ik_ok = False
    assert ik_ok == numpy_ok
    T_flange = ARM.flange_targets(T, T_TOOL_OBJECT[0])[0]
    T_flange[0, 1] += scale * 1e-6
    try:
        _as_pose_batch(T_flange)
        numpy_ok = True
    except InvalidPoseError:
        numpy_ok = False
    try:
        opw_inverse_kinematics(T_flange)
        solver_ok = True
    except InvalidPoseError:
        solver_ok = False
    assert solver_ok == numpy_ok


def test_a_nan_pose_without_validation_is_unreachable() -> None:
    T = _bad((0, 0, 3), math.nan)
    sol = ARM.ik(T, T_TOOL_OBJECT[0], Q, validate=False)
    assert not sol.reachable[0]
    assert sol.branch[0] == -1
    assert np.isnan(sol.q).all()
