"""``link_distances(cutoff=...)``: what is closer than the cutoff is measured exactly as without it (distance,
nearest obstacle, witness points); what is not reads as at least the cutoff. The command guard relies on it
to skip the obstacles that cannot be inside its margin."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from config.loader import load_cell
from config.schema import CapsuleObstacle, CylinderObstacle, Pose, SphereObstacle
from robots.collision.collision_scene import CollisionScene
from robots.kinematics.arm_model import ArmModel

_CELL = load_cell("inspection")
_CELL = _CELL.model_copy(
    update={
        "obstacles": [
            *_CELL.obstacles,
            CapsuleObstacle(name="bar", pose=Pose(position=(0.0, -0.2, 0.5)), radius=0.02, length=0.3),
            SphereObstacle(name="ball", pose=Pose(position=(0.2, -0.3, 0.4)), radius=0.05),
            CylinderObstacle(name="post", pose=Pose(position=(-0.3, -0.3, 0.3)), radius=0.03, length=0.6),
        ]
    }
)
_SCENE = CollisionScene(_CELL)
_ARM = ArmModel(_CELL.robots[0], _CELL.gripper)
_OTHER = ArmModel(_CELL.robots[1], _CELL.gripper)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), cutoff=st.floats(0.0, 0.3))
def test_below_the_cutoff_everything_is_as_without_it(seed: int, cutoff: float) -> None:
    rng = np.random.default_rng(seed)
    Q = rng.uniform(_ARM.q_lower, _ARM.q_upper, size=(6, 6))
    S, r = _ARM.capsule_segments(Q), _ARM.capsule_radii
    T = np.eye(4)
    T[:3, 3] = rng.uniform((-0.2, -0.2, 0.3), (0.2, 0.2, 0.6))
    other = (
        _OTHER.capsule_segments(rng.uniform(_OTHER.q_lower, _OTHER.q_upper, size=(1, 6)))[0],
        _OTHER.capsule_radii,
    )
    options = {"T_world_object": T, "others": {"R2": other}, "exclude_links_from_los": [8, 9]}
    full = _SCENE.link_distances(S, r, **options)  # type: ignore[arg-type]
    cut = _SCENE.link_distances(S, r, cutoff=cutoff, **options)  # type: ignore[arg-type]
    below = full.distance < cutoff
    np.testing.assert_array_equal(cut.distance[below], full.distance[below])
    np.testing.assert_array_equal(cut.nearest[below], full.nearest[below])
    np.testing.assert_array_equal(cut.point_on_link[below], full.point_on_link[below])
    np.testing.assert_array_equal(cut.point_on_obstacle[below], full.point_on_obstacle[below])
    assert np.all(cut.distance[~below] >= cutoff)
    assert np.all(cut.distance >= full.distance)


def test_a_cutoff_below_every_distance_measures_nothing_closer() -> None:
    Q = np.array([[0.0, 0.3, 1.2, 0.0, 1.2, 0.0]])
    S, r = _ARM.capsule_segments(Q), _ARM.capsule_radii
    T = np.eye(4)
    T[:3, 3] = (0.0, 0.0, 0.45)
    full = _SCENE.link_distances(S, r, T_world_object=T)
    cut = _SCENE.link_distances(S, r, T_world_object=T, cutoff=float(full.distance.min()) - 0.01)
    assert np.all(cut.distance >= full.distance.min() - 0.01)
    # and a cutoff above every distance is the full query
    same = _SCENE.link_distances(S, r, T_world_object=T, cutoff=float(full.distance.max()) + 1.0)
    np.testing.assert_array_equal(same.distance, full.distance)
    np.testing.assert_array_equal(same.nearest, full.nearest)
