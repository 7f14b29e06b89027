"""ArmModel: batched FK and object Jacobian vs pinocchio, capsules vs coal, limits vs the manual."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from config.schema import GripperConfig, Pose, RobotConfig
from robots.errors import InvalidInputError, ModelError
from robots.geometry.se3 import pose_error, pose_matrix, translation
from robots.kinematics.arm_model import ArmModel

URDF = RobotConfig(id="R").urdf_path()
GRIPPER = GripperConfig()

unit = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(unit, unit, unit, unit).filter(lambda q: sum(c * c for c in q) > 0.1)
positions = st.tuples(*(st.floats(-2.0, 2.0, allow_nan=False),) * 3)
seeds = st.integers(0, 2**32 - 1)


def make_arm(position=(0.0, 0.0, 0.0), orientation=(1.0, 0.0, 0.0, 0.0), **robot_kw) -> ArmModel:
    return ArmModel(
        RobotConfig(id="R1", base=Pose(position=position, orientation=orientation), **robot_kw), GRIPPER
    )


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return make_arm((0.3, -0.4, 0.05), (0.8, 0.1, -0.2, 0.5))


def random_q(arm: ArmModel, rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(arm.q_lower, arm.q_upper, size=(n, 6))


def random_T(rng: np.random.Generator) -> np.ndarray:
    return pose_matrix(rng.uniform(-0.2, 0.2, 3), rng.normal(size=4))


def reference_model() -> tuple[pin.Model, pin.Data]:
    """The URDF as pinocchio loads it, untouched (base at the origin)."""
    model = pin.buildModelFromUrdf(str(URDF))
    return model, model.createData()


# ------------------------------------------------------------------------------------------------------------
# forward kinematics


@settings(max_examples=25, deadline=None)
@given(position=positions, orientation=quats, seed=seeds)
def test_batched_fk_equals_pinocchio_for_random_base_and_q(position, orientation, seed):
    arm = make_arm(position, orientation)
    rng = np.random.default_rng(seed)
    Q = random_q(arm, rng, 8)
    model, data = reference_model()
    flange = model.getFrameId("flange")
    joints = arm.joint_poses(Q)
    flanges = arm.flange_poses(Q)
    tools = arm.tool_poses(Q)
    for k, q in enumerate(Q):
        pin.framesForwardKinematics(model, data, q)
        expected_joints = np.stack([arm.T_world_base @ data.oMi[i].homogeneous for i in range(1, 7)])
        expected_flange = arm.T_world_base @ data.oMf[flange].homogeneous
        np.testing.assert_allclose(joints[k], expected_joints, atol=1e-12)
        np.testing.assert_allclose(flanges[k], expected_flange, atol=1e-12)
        np.testing.assert_allclose(tools[k], expected_flange @ translation(0, 0, GRIPPER.length), atol=1e-12)


def test_pinocchio_model_of_the_arm_gives_world_poses(arm):
    """The base is composed into the model: pinocchio's own oMf (flange, added tool frame) are world poses."""
    data = arm.model.createData()
    Q = random_q(arm, np.random.default_rng(1), 5)
    tool = arm.model.getFrameId("tool")
    for q, T_tool in zip(Q, arm.tool_poses(Q), strict=True):
        pin.framesForwardKinematics(arm.model, data, q)
        np.testing.assert_allclose(data.oMf[tool].homogeneous, T_tool, atol=1e-12)
        np.testing.assert_allclose(arm.tool_pose(q), T_tool, atol=1e-15)


def test_flange_at_zero_is_straight_up_in_the_base_frame():
    arm = make_arm()
    T = arm.flange_poses(np.zeros(6))[0]
    np.testing.assert_allclose(T[:3, 3], (0.0, 0.049, 1.006), atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(arm.tool_pose(np.zeros(6))[:3, 3], (0.0, 0.049, 1.006 + GRIPPER.length), atol=1e-12)


def test_object_poses_accept_one_grasp_or_one_per_sample(arm):
    rng = np.random.default_rng(2)
    Q = random_q(arm, rng, 4)
    T_to = np.stack([random_T(rng) for _ in range(4)])
    per_sample = arm.object_poses(Q, T_to)
    for k in range(4):
        np.testing.assert_allclose(arm.object_poses(Q[k : k + 1], T_to[k])[0], per_sample[k], atol=1e-15)
        np.testing.assert_allclose(per_sample[k], arm.tool_pose(Q[k]) @ T_to[k], atol=1e-12)
        np.testing.assert_allclose(arm.object_pose(Q[k], T_to[k]), per_sample[k], atol=1e-15)


# ------------------------------------------------------------------------------------------------------------
# object Jacobian


@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_object_jacobian_equals_pinocchio_local_world_aligned(arm, seed):
    rng = np.random.default_rng(seed)
    T_tool_object = random_T(rng)
    model = pin.Model(arm.model)
    flange = model.frames[model.getFrameId("flange")]
    placement = flange.placement * pin.SE3(arm.T_flange_tool @ T_tool_object)
    obj = model.addFrame(pin.Frame("object", flange.parentJoint, placement, pin.FrameType.OP_FRAME))
    data = model.createData()
    Q = random_q(arm, rng, 6)
    J = arm.object_jacobians(Q, T_tool_object)
    T = arm.object_poses(Q, T_tool_object)
    for k, q in enumerate(Q):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        expected = pin.getFrameJacobian(model, data, obj, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J[k], expected, atol=1e-12)
        np.testing.assert_allclose(T[k], data.oMf[obj].homogeneous, atol=1e-12)


def test_object_jacobian_equals_finite_differences_of_object_poses(arm):
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(5):
        q = random_q(arm, rng, 1)[0]
        T_to = random_T(rng)
        J = arm.object_jacobian(q, T_to)
        Qp = q + h * np.eye(6)
        Qm = q - h * np.eye(6)
        Tp, Tm = arm.object_poses(Qp, T_to), arm.object_poses(Qm, T_to)
        for i in range(6):
            v = (Tp[i, :3, 3] - Tm[i, :3, 3]) / (2 * h)
            w = pin.log3(Tp[i, :3, :3] @ Tm[i, :3, :3].T) / (2 * h)  # world angular velocity
            np.testing.assert_allclose(J[:3, i], v, atol=1e-7)
            np.testing.assert_allclose(J[3:, i], w, atol=1e-7)


def test_poses_and_jacobians_in_one_pass_match_separate_calls(arm):
    rng = np.random.default_rng(4)
    Q = random_q(arm, rng, 50)
    T_to = random_T(rng)
    T, J = arm.object_poses_and_jacobians(Q, T_to)
    np.testing.assert_array_equal(T, arm.object_poses(Q, T_to))
    np.testing.assert_array_equal(J, arm.object_jacobians(Q, T_to))


# ------------------------------------------------------------------------------------------------------------
# capsules


def urdf_cylinders() -> dict[str, tuple[float, float]]:
    """(radius, length) of every collision <cylinder>, per link, read from the URDF text itself."""
    out = {}
    for link in ET.parse(URDF).getroot().iter("link"):
        for cyl in link.iterfind("collision/geometry/cylinder"):
            out[str(link.get("name"))] = (float(cyl.get("radius", "nan")), float(cyl.get("length", "nan")))
    return out


def test_link_collision_geometry_is_coal_capsules_with_the_urdf_sizes(arm):
    cylinders = urdf_cylinders()
    assert len(cylinders) == 7
    by_name = {o.name: o for o in arm.collision_model.geometryObjects}
    for link, (radius, length) in cylinders.items():
        geom = by_name[link].geometry
        assert isinstance(geom, coal.Capsule)
        assert geom.radius == pytest.approx(radius, abs=1e-15)
        assert 2.0 * geom.halfLength == pytest.approx(length, abs=1e-15)
        spec = next(c for c in arm.capsules if c.name == link)
        assert (spec.radius, 2.0 * spec.half_length) == pytest.approx((radius, length), abs=1e-15)
    assert all(isinstance(o.geometry, coal.Capsule) for o in arm.collision_model.geometryObjects)
    assert [o.name for o in arm.collision_model.geometryObjects] == [c.name for c in arm.capsules]
    np.testing.assert_array_equal(arm.capsule_radii, [c.radius for c in arm.capsules])


def capsule_distance(a: coal.Capsule, T_a: np.ndarray, b: coal.Capsule, T_b: np.ndarray) -> float:
    res = coal.DistanceResult()
    return coal.distance(
        a, coal.Transform3s(T_a[:3, :3], T_a[:3, 3]), b, coal.Transform3s(T_b[:3, :3], T_b[:3, 3]),
        coal.DistanceRequest(), res,
    )  # fmt: skip


def test_coal_capsule_takes_the_full_cylinder_length_and_distances_are_analytic(arm):
    by_name = {o.name: o.geometry for o in arm.collision_model.geometryObjects}
    upper, fore = by_name["link_2"], by_name["link_4"]  # r 0.08 / length 0.29, r 0.065 / length 0.12
    # coaxial, end to end: gap = dz − (L1 + L2)/2 − r1 − r2 (so the constructor's length is the full length)
    dz = 1.0
    d = capsule_distance(upper, np.eye(4), fore, translation(0, 0, dz))
    assert d == pytest.approx(dz - (0.29 + 0.12) / 2 - 0.08 - 0.065, abs=1e-9)
    # parallel side by side: gap = dx − r1 − r2
    d = capsule_distance(upper, np.eye(4), fore, translation(0.5, 0, 0.05))
    assert d == pytest.approx(0.5 - 0.08 - 0.065, abs=1e-9)


def test_capsule_segments_follow_the_placed_coal_geometry(arm):
    """Segments are the axes of pinocchio's placed collision objects (updateGeometryPlacements)."""
    data = arm.model.createData()
    gdata = pin.GeometryData(arm.collision_model)
    Q = random_q(arm, np.random.default_rng(5), 4)
    S = arm.capsule_segments(Q)
    assert S.shape == (4, len(arm.capsules), 2, 3)
    for k, q in enumerate(Q):
        pin.updateGeometryPlacements(arm.model, data, arm.collision_model, gdata, q)
        for c, spec in enumerate(arm.capsules):
            oMg = gdata.oMg[c].homogeneous
            np.testing.assert_allclose(S[k, c].mean(axis=0), oMg[:3, 3], atol=1e-12)
            axis = S[k, c, 1] - S[k, c, 0]
            np.testing.assert_allclose(np.linalg.norm(axis), 2 * spec.half_length, atol=1e-12)
            if spec.half_length > 0:
                assert abs(axis @ oMg[:3, 2]) == pytest.approx(2 * spec.half_length, abs=1e-12)


def test_distance_between_two_link_capsules_matches_the_segments(arm):
    """coal's distance between placed capsules = segment–segment distance − r1 − r2 (two links of the arm)."""
    data = arm.model.createData()
    gdata = pin.GeometryData(arm.collision_model)
    i, j = (
        [c.name for c in arm.capsules].index("link_2"),
        [c.name for c in arm.capsules].index("gripper_body"),
    )
    q = np.array([0.0, 0.4, 2.2, 0.0, 1.5, 0.0])  # wrist folded back toward the upper arm
    pin.updateGeometryPlacements(arm.model, data, arm.collision_model, gdata, q)
    d = capsule_distance(
        arm.collision_model.geometryObjects[i].geometry, gdata.oMg[i].homogeneous,
        arm.collision_model.geometryObjects[j].geometry, gdata.oMg[j].homogeneous,
    )  # fmt: skip
    seg = arm.capsule_segments(q)[0]
    # segment–segment distance by dense sampling (both short segments)
    t = np.linspace(0.0, 1.0, 2001)
    P = seg[i, 0] + t[:, None] * (seg[i, 1] - seg[i, 0])
    R = seg[j, 0] + t[:, None] * (seg[j, 1] - seg[j, 0])
    dmin = np.min(np.linalg.norm(P[:, None, :] - R[None, :, :], axis=-1))
    assert d == pytest.approx(dmin - arm.capsule_radii[i] - arm.capsule_radii[j], abs=2e-4)


def test_fingers_are_jaw_width_apart(arm):
    names = [c.name for c in arm.capsules]
    a, b = names.index("gripper_finger_pos_y"), names.index("gripper_finger_neg_y")
    q = random_q(arm, np.random.default_rng(6), 1)
    for width in (GRIPPER.jaw_opening, 0.06, 0.0):
        seg = arm.capsule_segments(q, jaw_width=width)[0]
        gap = np.linalg.norm(seg[a, 0] - seg[b, 0]) - arm.capsule_radii[a] - arm.capsule_radii[b]
        assert gap == pytest.approx(width, abs=1e-12)
        # finger tips end at the TCP plane, the fingers' direction is the tool's approach axis
        T_tool = arm.tool_pose(q[0])
        tip = seg[a, 1] + arm.capsule_radii[a] * T_tool[:3, 2]
        assert (tip - T_tool[:3, 3]) @ T_tool[:3, 2] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(InvalidInputError):
        arm.capsule_segments(q, jaw_width=GRIPPER.jaw_opening + 0.01)


# ------------------------------------------------------------------------------------------------------------
# limits, speeds, bad input


def test_limits_and_speeds_match_the_urdf_and_the_manual():
    arm = make_arm()
    model, _ = reference_model()
    np.testing.assert_array_equal(arm.q_lower, model.lowerPositionLimit)
    np.testing.assert_array_equal(arm.q_upper, model.upperPositionLimit)
    np.testing.assert_allclose(np.degrees(arm.v_max), [287, 287, 319, 410, 320, 700], atol=0.01)
    slow = make_arm(speed_scale=0.5)
    np.testing.assert_allclose(slow.v_max, 0.5 * arm.v_max, rtol=1e-15)
    # the paper's table (rad) where it is inside the manual's range
    np.testing.assert_allclose(arm.q_lower, [-2.7925, -2.2, -2.3475, -3.1, -1.9, -3.1])
    np.testing.assert_allclose(arm.q_upper, [2.7925, 2.2, 2.3292, 3.1, 2.1, 3.1])


def test_configured_limits_narrow_and_cannot_widen_the_urdf():
    narrow = make_arm(joint_lower=(-1.0,) * 6, joint_upper=(1.0,) * 6)
    np.testing.assert_array_equal(narrow.q_upper, np.ones(6))
    assert narrow.within_limits(np.zeros((1, 6)))[0]
    assert not narrow.within_limits(np.full((1, 6), 1.01))[0]
    with pytest.raises(ModelError, match="exceed"):
        make_arm(joint_lower=(-4.0,) * 6, joint_upper=(1.0,) * 6)
    with pytest.raises(ModelError, match="lower < upper"):
        make_arm(joint_lower=(0.5,) * 6, joint_upper=(0.1,) * 6)


def test_missing_urdf_is_a_clear_model_error():
    with pytest.raises(ModelError, match="not found"):
        ArmModel(RobotConfig(id="R9", urdf="/nonexistent/rx60.urdf"), GRIPPER)


@pytest.mark.parametrize(
    "Q",
    [np.zeros((3, 5)), np.zeros((2, 3, 6)), np.array([[0.0, np.nan, 0, 0, 0, 0]]), np.full((1, 6), np.inf)],
)
def test_bad_configurations_are_refused(arm, Q):
    with pytest.raises(InvalidInputError):
        arm.tool_poses(Q)
    with pytest.raises(InvalidInputError):
        arm.capsule_segments(Q)


def test_non_rigid_or_mismatched_object_transform_is_refused(arm):
    Q = np.zeros((3, 6))
    with pytest.raises(InvalidInputError, match="rigid"):
        arm.object_poses(Q, np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(InvalidInputError, match="3 poses"):
        arm.object_jacobians(Q, np.stack([np.eye(4)] * 2))
    with pytest.raises(InvalidInputError):
        arm.object_jacobian(np.zeros(6), np.stack([np.eye(4)] * 2))


# ------------------------------------------------------------------------------------------------------------
# inverse kinematics through the object frame


@settings(max_examples=20, deadline=None)
@given(position=positions, orientation=quats, seed=seeds)
def test_ik_round_trip_through_object_frames(position, orientation, seed):
    """FK(q) of the object → ik → the same object pose, within limits; q itself is the nearest branch."""
    arm = make_arm(position, orientation)
    rng = np.random.default_rng(seed)
    Q = random_q(arm, rng, 20)
    T_to = random_T(rng)
    T_world_object = arm.object_poses(Q, T_to)
    sol = arm.ik(T_world_object, T_to, Q)
    assert sol.reachable.all()
    assert arm.within_limits(sol.q).all()
    dp, dr = pose_error(arm.object_poses(sol.q, T_to), T_world_object)
    assert dp.max() < 1e-9
    assert dr.max() < 1e-7  # arccos of a trace: ~1e-8 resolution near 0
    # nearest to q itself is q (to the IK's precision) unless at a wrist singularity
    regular = np.abs(np.sin(Q[:, 4])) > 1e-3
    np.testing.assert_allclose(sol.q[regular], Q[regular], atol=1e-7)
    everything = arm.ik_all(T_world_object, T_to)
    assert everything.q.shape == (20, 8, 6)
    assert (everything.valid.sum(axis=1) >= 1).all()


def test_ik_with_one_grasp_per_row_and_unreachable_poses(arm):
    rng = np.random.default_rng(7)
    Q = random_q(arm, rng, 6)
    T_to = np.stack([random_T(rng) for _ in range(6)])
    T_wo = arm.object_poses(Q, T_to)
    far = T_wo.copy()
    far[:, :3, 3] += 5.0  # 5 m away from the arm: out of reach
    sol = arm.ik(np.concatenate([T_wo, far]), np.concatenate([T_to, T_to]), np.zeros(6))
    np.testing.assert_array_equal(sol.reachable, [True] * 6 + [False] * 6)
    assert np.isnan(sol.q[6:]).all()
    np.testing.assert_allclose(arm.object_poses(sol.q[:6], T_to), T_wo, atol=1e-9)


def test_ik_refuses_when_the_opw_parameters_do_not_fit_the_urdf():
    from robots.kinematics.opw_parameters import OpwParameters

    wrong = OpwParameters(a1=0.0, a2=0.0, b=0.049, c1=0.341, c2=0.400, c3=0.400, c4=0.065)  # an RX60L
    arm = ArmModel(RobotConfig(id="R1"), GRIPPER, opw_params=wrong)
    with pytest.raises(ModelError, match="OPW"):
        arm.ik(np.eye(4), np.eye(4), np.zeros(6))
