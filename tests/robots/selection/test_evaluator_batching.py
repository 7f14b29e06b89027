"""The cycle's cross-robot batching computes, robot by robot, what one call per robot computes."""

from __future__ import annotations

import numpy as np
import pytest

from config.loader import load_cell
from config.schema import Pose, RobotConfig
from robots.collision.collision_scene import CollisionScene
from robots.collision.errors import ShapeMismatchError
from robots.geometry.se3 import pose_inverse, pose_matrix, quat_exp
from robots.kinematics.arm_model import ArmModel, ik_arms
from robots.kinematics.cube_grasps import object_grasps


def _targets(rng: np.random.Generator, n: int) -> np.ndarray:
    return pose_matrix(
        np.array([0.0, 0.0, 0.45]) + rng.normal(scale=0.05, size=(n, 3)),
        quat_exp(rng.normal(scale=0.4, size=(n, 3))),
    )


def test_ik_of_several_arms_in_one_call_equals_each_arms_own_ik() -> None:
    cell = load_cell("inspection")
    third = RobotConfig(id="R3", base=Pose(position=(-0.6, 0.0, 0.0)), home_q=(0.0, 0.3, 1.2, 0.0, 1.2, 0.0))
    arms = [ArmModel(r, cell.gripper) for r in (*cell.robots, third)]
    rng = np.random.default_rng(7)
    T_to_all = pose_inverse(object_grasps(cell.object))
    T_wo = [_targets(rng, n) for n in (30, 1, 17)]
    T_to = [T_to_all[np.arange(T.shape[0]) % 6] for T in T_wo]
    q_ref = [np.array(a.q_lower * 0.1) for a in arms]
    batched = ik_arms(arms, T_wo, T_to, q_ref)
    assert len(batched) == 3
    for arm, T, Tt, q, b in zip(arms, T_wo, T_to, q_ref, batched, strict=True):
        a = arm.ik(T, Tt, q, validate=False)
        np.testing.assert_array_equal(a.reachable, b.reachable)
        np.testing.assert_array_equal(a.branch, b.branch)
        np.testing.assert_array_equal(a.q[a.reachable], b.q[b.reachable])
    assert any(b.reachable.any() for b in batched)
    assert not all(b.reachable.all() for b in batched)


def test_masked_other_arms_equal_one_query_per_arm_with_the_others_only() -> None:
    cell = load_cell("inspection")
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    scene = CollisionScene(cell)
    rng = np.random.default_rng(3)
    Q = {rid: rng.uniform(a.q_lower, a.q_upper, size=(5, 6)) for rid, a in arms.items()}
    now = {
        rid: a.capsule_segments(np.array(r.home_q)[None])[0]
        for (rid, a), r in zip(arms.items(), cell.robots, strict=True)
    }
    others = {rid: (now[rid], arms[rid].capsule_radii) for rid in arms}
    radii = arms["R1"].capsule_radii
    S = np.concatenate([arms[rid].capsule_segments(Q[rid]) for rid in arms])
    T_obj = pose_matrix(np.array([0.0, 0.0, 0.45]), np.array([1.0, 0.0, 0.0, 0.0]))
    owner = np.repeat(list(arms), 5)
    both = scene.link_distances(
        S, radii, T_world_object=T_obj, others=others, exclude_others={rid: owner == rid for rid in arms}
    )
    for i, rid in enumerate(arms):
        alone = scene.link_distances(
            S[5 * i : 5 * i + 5],
            radii,
            T_world_object=T_obj,
            others={oid: o for oid, o in others.items() if oid != rid},
        )
        np.testing.assert_array_equal(both.distance[5 * i : 5 * i + 5], alone.distance)
        np.testing.assert_array_equal(both.nearest[5 * i : 5 * i + 5], alone.nearest)
        assert rid not in set(both.nearest[5 * i : 5 * i + 5].ravel())  # never its own arm
    with pytest.raises(ShapeMismatchError):
        scene.link_distances(
            S, radii, T_world_object=T_obj, others=others, exclude_others={"R1": owner[:3] == "R1"}
        )
    with pytest.raises(ValueError, match="not one of the others"):
        scene.link_distances(S, radii, T_world_object=T_obj, others=others, exclude_others={"R9": owner == "R1"})


def test_deviation_window_rows_follow_the_errors_oldest_first_when_full() -> None:
    from robots.prediction.prediction_deviation import JointPredictionDeviation

    cell = load_cell("inspection")
    cell.method.prediction.min_error_samples = 2
    cell.method.prediction.deviation_floor_fraction = 0.0  # the window's plain RMS
    dev = JointPredictionDeviation(cell.method.prediction, step_s=0.144, max_error_samples=5)
    rng = np.random.default_rng(0)
    errors = rng.normal(scale=0.01, size=(12, 6))
    for i, e in enumerate(errors):
        dev.add_error(1, e)
        window = errors[max(0, i - 4) : i + 1]  # the last 5
        if len(window) >= 2:
            np.testing.assert_array_equal(dev.std()[1], np.sqrt(np.mean(window * window, axis=0)))
    dev.reset()
    np.testing.assert_array_equal(dev.std()[1], cell.method.prediction.prior_joint_std)
