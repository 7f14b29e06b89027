"""OPW closed-form IK of the RX60 against pinocchio's FK of the URDF (the reference)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robots.kinematics.kinematics_errors import InvalidJointInputError, InvalidPoseError
from robots.kinematics.opw_inverse_kinematics import (
    RX60_OPW,
    OpwSolutions,
    forward_kinematics_opw,
    nearest_solution,
    opw_inverse_kinematics,
    solutions_within_limits,
)
from robots.kinematics.opw_parameters import OpwParameters

URDF = Path(__file__).resolve().parents[3] / "robots" / "description" / "rx60.urdf"
MODEL = pin.buildModelFromUrdf(str(URDF))
DATA = MODEL.createData()
FLANGE = MODEL.getFrameId("flange")
Q_LOWER = MODEL.lowerPositionLimit.copy()
Q_UPPER = MODEL.upperPositionLimit.copy()
TOL = 1e-9

settings.register_profile("opw", max_examples=60, deadline=None)
settings.load_profile("opw")


def pin_fk(q: np.ndarray) -> np.ndarray:
    """T_base_flange (4, 4) by pinocchio from the URDF."""
    pin.framesForwardKinematics(MODEL, DATA, np.asarray(q, dtype=np.float64))
    return DATA.oMf[FLANGE].homogeneous.copy()


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """Position [m] and rotation [rad] distance between two poses (pinocchio's log3)."""
    dp = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    dr = float(np.linalg.norm(pin.log3(T_a[:3, :3].T @ T_b[:3, :3])))
    return dp, dr


def joint_vectors(lower: np.ndarray = Q_LOWER, upper: np.ndarray = Q_UPPER) -> st.SearchStrategy[np.ndarray]:
    return st.tuples(*[st.floats(float(lo), float(hi)) for lo, hi in zip(lower, upper, strict=True)]).map(
        lambda t: np.array(t, dtype=np.float64)
    )


def angle_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a − b wrapped into [−π, π] [rad]."""
    return np.remainder(np.asarray(a) - np.asarray(b) + math.pi, 2 * math.pi) - math.pi


def wrist_centre_xy_offset(q: np.ndarray) -> float:
    """s = √(Cx² + Cy² − b²) [m]: 0 when the wrist centre is on the shoulder singular line."""
    T = pin_fk(q)
    c = T[:3, 3] - RX60_OPW.c4 * T[:3, 2]
    return math.sqrt(max(c[0] ** 2 + c[1] ** 2 - RX60_OPW.b**2, 0.0))


def away_from_singularities(q: np.ndarray, margin: float = 1e-3) -> bool:
    """Neither wrist (q5), elbow (q3) nor shoulder singular, so the 8 branches are distinct and well-posed."""
    return abs(math.sin(q[4])) > margin and abs(math.sin(q[2])) > margin and wrist_centre_xy_offset(q) > margin


@given(joint_vectors())
def test_numpy_fk_matches_pinocchio_fk_of_the_urdf(q: np.ndarray) -> None:
    np.testing.assert_allclose(forward_kinematics_opw(q)[0], pin_fk(q), atol=1e-12)


def test_rx60_zero_pose_is_straight_up_with_the_flange_at_1006_mm() -> None:
    np.testing.assert_allclose(pin_fk(np.zeros(6))[:3, 3], [0.0, 0.049, 1.006], atol=1e-12)
    np.testing.assert_allclose(forward_kinematics_opw(np.zeros(6))[0], pin_fk(np.zeros(6)), atol=1e-12)


@given(joint_vectors())
def test_every_valid_branch_reaches_the_pose_by_pinocchio(q: np.ndarray) -> None:
    T = pin_fk(q)
    sol = opw_inverse_kinematics(T)
    assert sol.q.shape == (1, 8, 6)
    assert sol.valid.shape == (1, 8)
    assert sol.valid.any()
    for branch in np.flatnonzero(sol.valid[0]):
        dp, dr = pose_error(pin_fk(sol.q[0, branch]), T)
        assert dp <= TOL
        assert dr <= TOL
    assert np.isnan(sol.q[0, ~sol.valid[0]]).all()


@given(joint_vectors())
def test_fk_then_ik_recovers_q_among_the_solutions_within_limits(q: np.ndarray) -> None:
    assume(away_from_singularities(q))
    sol = solutions_within_limits(opw_inverse_kinematics(pin_fk(q)), Q_LOWER, Q_UPPER)
    joint_error = np.abs(sol.q[0] - q).max(axis=1)  # NaN on invalid branches
    assert np.nanmin(joint_error) <= TOL


@given(joint_vectors())
def test_a_generic_pose_without_limits_has_8_distinct_solutions(q: np.ndarray) -> None:
    assume(away_from_singularities(q, margin=1e-2))
    sol = opw_inverse_kinematics(pin_fk(q))
    assert sol.valid.all()
    pairwise = np.abs(sol.q[0][:, None, :] - sol.q[0][None, :, :]).max(axis=2)
    assert (pairwise[~np.eye(8, dtype=bool)] > 1e-6).all()


@given(joint_vectors(), st.sampled_from([0, 1, 2, 3, 4, 5]))
def test_every_solution_within_limits_is_within_limits(q: np.ndarray, shrink_joint: int) -> None:
    lower = Q_LOWER.copy()
    upper = Q_UPPER.copy()
    lower[shrink_joint] *= 0.5  # narrower limits make some branches of the pose out of range
    upper[shrink_joint] *= 0.5
    full = opw_inverse_kinematics(pin_fk(q))
    sol = solutions_within_limits(full, lower, upper)
    qv = sol.q[sol.valid]
    assert ((qv >= lower) & (qv <= upper)).all()
    assert np.isnan(sol.q[~sol.valid]).all()
    assert not (sol.valid & ~full.valid).any()
    # a branch dropped by the limits had a joint outside them in every 2π representative
    for branch in np.flatnonzero(full.valid[0] & ~sol.valid[0]):
        qb = full.q[0, branch]
        inside = [
            any(lo <= v + s <= hi for s in (-2 * math.pi, 0.0, 2 * math.pi))
            for v, lo, hi in zip(qb, lower, upper, strict=True)
        ]
        assert not all(inside)


def test_limits_wrap_a_joint_by_2pi_when_that_lands_inside() -> None:
    q = np.array([0.3, -0.4, 1.1, 0.5, 0.8, -2.0])
    lower = Q_LOWER.copy()
    upper = Q_UPPER.copy()
    lower[5], upper[5] = 0.0, 2 * math.pi  # a joint-6 range of [0, 2π]: −2.0 is 2π − 2.0 there
    sol = solutions_within_limits(opw_inverse_kinematics(pin_fk(q)), lower, upper)
    expected = q.copy()
    expected[5] += 2 * math.pi
    assert np.nanmin(np.abs(sol.q[0] - expected).max(axis=1)) <= TOL
    for branch in np.flatnonzero(sol.valid[0]):
        dp, dr = pose_error(pin_fk(sol.q[0, branch]), pin_fk(q))
        assert max(dp, dr) <= TOL


@given(
    st.floats(1.02, 3.0),
    st.floats(-math.pi, math.pi),
    st.floats(-1.4, 1.4),
    arrays(np.float64, 3, elements=st.floats(-math.pi, math.pi)),
)
def test_a_pose_beyond_reach_has_no_solution(distance: float, azimuth: float, elevation: float, rv) -> None:
    """The wrist centre is at most √((c2 + c3)² + b²) = 0.602 m from the shoulder centre (0, 0, 0.341) and the
    flange c4 = 0.065 m beyond it, so a flange 1.02 m or more from that centre is out of reach in any
    orientation (the arm's whole length, 1.006 m from the base, is less)."""
    T = np.eye(4)
    T[:3, :3] = pin.exp3(rv)
    direction = [
        math.cos(elevation) * math.cos(azimuth),
        math.cos(elevation) * math.sin(azimuth),
        math.sin(elevation),
    ]
    T[:3, 3] = np.array([0.0, 0.0, 0.341]) + distance * np.array(direction)
    sol = opw_inverse_kinematics(T)
    assert not sol.valid.any()
    assert np.isnan(sol.q).all()


def flange_pose_with_wrist_centre(c: np.ndarray) -> np.ndarray:
    """Flange pointing +z with its wrist centre at c [m]."""
    T = np.eye(4)
    T[:3, 3] = c + np.array([0.0, 0.0, RX60_OPW.c4])
    return T


def test_a_wrist_centre_inside_the_49mm_offset_cylinder_has_no_solution() -> None:
    """Axis 4 runs 49 mm beside axis 1, so the wrist centre can never be nearer than b to the axis-1 line."""
    sol = opw_inverse_kinematics(flange_pose_with_wrist_centre(np.array([0.02, 0.01, 0.6])))
    assert not sol.valid.any()


def test_a_wrist_centre_near_the_shoulder_is_reachable_only_beyond_the_elbow_limits() -> None:
    """0.1 m from the shoulder needs |q3| ≈ 2.82 rad; the URDF's elbow range keeps ≥ 0.233 m (manual)."""
    c = np.array([0.0, RX60_OPW.b, RX60_OPW.c1]) + np.array([0.1, 0.0, 0.0])
    sol = opw_inverse_kinematics(flange_pose_with_wrist_centre(c))
    assert sol.valid.all()  # without limits: 2 shoulder × 2 elbow × 2 wrist
    assert not solutions_within_limits(sol, Q_LOWER, Q_UPPER).valid.any()


def test_home_pose_is_triply_singular_and_every_branch_is_q_zero() -> None:
    """q = 0: shoulder (s = 0), elbow (stretched) and wrist (q5 = 0) singular; all branches collapse to 0."""
    sol = opw_inverse_kinematics(pin_fk(np.zeros(6)))
    assert sol.valid.all()
    np.testing.assert_allclose(sol.q[0], 0.0, atol=TOL)


@given(joint_vectors())
def test_stretched_elbow_has_8_valid_but_only_4_distinct_solutions(q: np.ndarray) -> None:
    q = q.copy()
    q[2] = 0.0
    assume(abs(math.sin(q[4])) > 1e-2 and wrist_centre_xy_offset(q) > 1e-2)
    sol = opw_inverse_kinematics(pin_fk(q))
    assert sol.valid.all()
    elbow_gap = np.abs(angle_difference(sol.q[0, 0::2], sol.q[0, 1::2]))
    # The elbow branches coincide, up to rounding: a stretched elbow moves the wrist centre only to second
    # order, so double precision fixes q3 to ~√ε ≈ 4e-8 rad and the wrist absorbs that over sin q5 (≥ 1e-2).
    assert (elbow_gap[:, :3] <= 1e-6).all()
    assert (elbow_gap <= 1e-4).all()


@given(joint_vectors(), st.floats(-1e-13, 1e-13))
@example(np.array([0.0, 1.0, -1.0, 0.0, 0.0, 0.0]), 0.0)  # another arm branch is singular too (CI found it)
def test_wrist_singularity_puts_the_rotation_in_q6_with_q4_zero(q: np.ndarray, q5: float) -> None:
    q = q.copy()
    q[4] = q5
    assume(abs(math.sin(q[2])) > 1e-3)  # a stretched elbow fixes q3 only to √ε, and q5 absorbs the rest
    T = pin_fk(q)
    sol = opw_inverse_kinematics(T)
    assert sol.valid.any()
    singular = np.flatnonzero(sol.valid[0] & (np.abs(sol.q[0, :, 4]) < 1e-9))
    assert len(singular) >= 2  # the pose's own arm branch, with both wrist branches coinciding
    for branch in singular:
        qb = sol.q[0, branch]
        assert qb[3] == 0.0
        dp, dr = pose_error(pin_fk(qb), T)
        assert max(dp, dr) <= TOL
        # on the pose's own arm branch, q4 + q6 is what the pose defines (another arm branch that is singular
        # too, e.g. q1 − 2.75 rad for q = (0, 1, −1, 0, 0, 0), turns the wrist by another angle)
        if np.all(np.abs(angle_difference(qb[:3], q[:3])) <= 1e-6):
            assert abs(angle_difference(qb[5], q[3] + q[5])) <= 1e-9
    own = [b for b in singular if np.all(np.abs(angle_difference(sol.q[0, b, :3], q[:3])) <= 1e-6)]
    assert len(own) >= 2  # both wrist branches of the pose's own arm branch


@given(st.lists(joint_vectors(), min_size=1, max_size=12))
def test_batched_result_equals_per_pose_result(qs: list[np.ndarray]) -> None:
    T = np.stack([pin_fk(q) for q in qs])
    batched = opw_inverse_kinematics(T)
    for i in range(len(qs)):
        single = opw_inverse_kinematics(T[i])
        np.testing.assert_array_equal(batched.valid[i], single.valid[0])
        np.testing.assert_array_equal(batched.q[i], single.q[0])


def test_large_batches_across_blocks_equal_per_pose_results() -> None:
    rng = np.random.default_rng(7)
    Q = rng.uniform(Q_LOWER, Q_UPPER, (5000, 6))
    T = forward_kinematics_opw(Q)
    batched = opw_inverse_kinematics(T)
    for i in rng.choice(5000, 40, replace=False):
        single = opw_inverse_kinematics(T[i])
        np.testing.assert_array_equal(batched.valid[i], single.valid[0])
        np.testing.assert_array_equal(batched.q[i], single.q[0])


@given(
    arrays(np.float64, 3, elements=st.floats(-1.2, 1.2)),
    arrays(np.float64, 3, elements=st.floats(-math.pi, math.pi)),
)
def test_any_pose_gets_only_correct_branches(position: np.ndarray, rv: np.ndarray) -> None:
    """Arbitrary poses, many unreachable: whatever is returned valid reaches the pose (never a wrong one)."""
    T = np.eye(4)
    T[:3, :3] = pin.exp3(rv)
    T[:3, 3] = position
    sol = opw_inverse_kinematics(T)
    for branch in np.flatnonzero(sol.valid[0]):
        dp, dr = pose_error(pin_fk(sol.q[0, branch]), T)
        assert max(dp, dr) <= TOL


@given(
    joint_vectors(-np.full(6, math.pi), np.full(6, math.pi)),
    st.tuples(*[st.sampled_from([1, -1])] * 6),
    st.tuples(*[st.floats(-math.pi, math.pi)] * 6),
)
def test_offsets_and_sign_corrections_round_trip(q: np.ndarray, signs, offsets) -> None:
    params = OpwParameters(a1=0.15, a2=-0.1, b=0.0, c1=0.5, c2=0.6, c3=0.7, c4=0.1, offsets=offsets,
                           sign_corrections=signs)  # fmt: skip
    T = forward_kinematics_opw(q, params)
    sol = opw_inverse_kinematics(T, params)
    assert sol.valid.any()
    for branch in np.flatnonzero(sol.valid[0]):
        np.testing.assert_allclose(forward_kinematics_opw(sol.q[0, branch], params), T, atol=1e-9)
    theta = np.asarray(q) * np.asarray(signs) - np.asarray(offsets)  # internal angles
    if abs(math.sin(theta[4])) > 1e-3 and abs(math.sin(theta[2] + math.atan2(-0.1, 0.7))) > 1e-3:
        diff = angle_difference(sol.q[0], q)
        assert np.nanmin(np.abs(diff).max(axis=1)) <= 1e-7


def test_nearest_solution_picks_the_reference_branch() -> None:
    rng = np.random.default_rng(3)
    Q = rng.uniform(Q_LOWER * 0.9, Q_UPPER * 0.9, (50, 6))
    sol = solutions_within_limits(opw_inverse_kinematics(forward_kinematics_opw(Q)), Q_LOWER, Q_UPPER)
    near = nearest_solution(sol, Q + 1e-3)
    assert near.reachable.all()
    np.testing.assert_allclose(near.q, Q, atol=1e-9)
    np.testing.assert_array_equal(near.q, sol.q[np.arange(50), near.branch])


def test_nearest_solution_weights_change_the_choice() -> None:
    q = np.array([0.2, 0.3, 1.0, 0.4, 0.9, 0.1])
    sol = opw_inverse_kinematics(pin_fk(q))
    flipped = sol.q[0, 4]  # wrist-flipped twin: same arm joints, q4 ± π, −q5, q6 ± π
    ref = q.copy()
    ref[3:] = flipped[3:] + 0.05  # the wrist is near the flipped branch …
    ref[1] += 0.6  # … the arm slightly off
    assert nearest_solution(sol, ref).branch[0] == 4
    # heavy weights on q2 and zero on the wrist: the flipped and plain branches tie, lowest index wins
    assert nearest_solution(sol, ref, weights=[1, 1, 1, 0, 0, 0]).branch[0] == 0


def test_unreachable_rows_are_nan_with_branch_minus_one() -> None:
    T = np.stack([pin_fk(np.full(6, 0.3)), flange_pose_with_wrist_centre(np.array([2.0, 0.0, 0.3]))])
    near = nearest_solution(opw_inverse_kinematics(T), np.zeros(6))
    np.testing.assert_array_equal(near.reachable, [True, False])
    np.testing.assert_array_equal(near.branch[1], -1)
    assert np.isnan(near.q[1]).all()
    assert np.isfinite(near.q[0]).all()


@pytest.mark.parametrize(
    ("mutate", "reason"),
    [
        (lambda T: T.__setitem__((1, 0, 3), np.nan), "non-finite"),
        (lambda T: T.__setitem__((1, 0, 0), 1.1), "orthonormal"),
        (lambda T: T.__setitem__((1, slice(None), 0), -T[1, :, 0]), "orthonormal"),  # a reflection
        (lambda T: T.__setitem__((1, 3, 0), 0.5), "bottom row"),
    ],
)
def test_bad_poses_are_refused_with_the_row_and_reason(mutate, reason: str) -> None:
    T = np.stack([pin_fk(np.full(6, 0.3))] * 3)
    mutate(T)
    with pytest.raises(InvalidPoseError, match=reason) as info:
        opw_inverse_kinematics(T)
    assert info.value.indices == (1,)


def test_bad_shapes_are_refused() -> None:
    with pytest.raises(InvalidPoseError, match="shape"):
        opw_inverse_kinematics(np.eye(3))
    sol = opw_inverse_kinematics(np.stack([pin_fk(np.full(6, 0.3))] * 2))
    with pytest.raises(InvalidJointInputError, match="q_ref"):
        nearest_solution(sol, np.zeros((3, 6)))
    with pytest.raises(InvalidJointInputError, match="weights"):
        nearest_solution(sol, np.zeros(6), weights=[1, 1, 1, -1, 1, 1])
    with pytest.raises(InvalidJointInputError, match="limits"):
        solutions_within_limits(sol, Q_UPPER, Q_LOWER)
    with pytest.raises(InvalidJointInputError, match="q"):
        forward_kinematics_opw(np.zeros(5))


def test_results_are_frozen() -> None:
    sol = opw_inverse_kinematics(pin_fk(np.full(6, 0.3)))
    assert isinstance(sol, OpwSolutions)
    with pytest.raises(AttributeError):
        sol.q = np.zeros((1, 8, 6))  # type: ignore[misc]
