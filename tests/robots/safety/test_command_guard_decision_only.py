"""``CommandGuard.check(..., report_distance=False)`` (the controller's calls: no distance reported, the
scene only asked what is inside the margins, a zero step not measured) decides every command exactly as the
full check: the same acceptance, the same command and the same reason."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from config.schema import BoxObstacle, CameraConfig, CapsuleObstacle, CylinderObstacle, Pose, SphereObstacle
from robots.collision.collision_scene import CollisionScene
from robots.collision.segment_distance import capsule_pair_distances
from robots.kinematics.arm_model import ArmModel
from robots.safety.command_guard import CommandGuard
from tests.robots.planning.two_arm_cell import two_arm_cell

T_C = 0.018

_CELL = two_arm_cell(camera=True).model_copy(
    update={
        "camera": CameraConfig(pose=Pose(position=(0.1, 0.0, 0.02))),
        "obstacles": [
            BoxObstacle(name="table", pose=Pose(position=(0.0, 0.0, -0.05)), size=(0.4, 0.4, 0.1)),
            CylinderObstacle(
                name="pipe",
                pose=Pose(position=(0.1, 0.25, 0.3), orientation=(0.7071, 0.7071, 0, 0)),
                radius=0.03,
                length=0.6,
            ),
            CapsuleObstacle(name="bar", pose=Pose(position=(-0.1, -0.25, 0.45)), radius=0.02, length=0.3),
            SphereObstacle(name="ball", pose=Pose(position=(0.3, -0.2, 0.5)), radius=0.05),
        ],
    }
)
_ARMS = {r.id: ArmModel(r, _CELL.gripper) for r in _CELL.robots}


def _guard() -> CommandGuard:
    return CommandGuard.for_cell(_CELL, _ARMS, CollisionScene(_CELL), comm_period_s=T_C)


_FULL, _FAST = _guard(), _guard()
_T_OBJECT = np.eye(4)
_T_OBJECT[:3, 3] = (0.1, 0.0, 0.3)


def _inside_pool() -> tuple[np.ndarray, np.ndarray]:
    """R1 configurations with a capsule inside the safety distance of an obstacle or the line of sight, and
    R2 configurations with a capsule inside it of R1's start configuration (rejection sampling, fixed seed)."""
    rng = np.random.default_rng(7)
    arm, other = _ARMS["R1"], _ARMS["R2"]
    Q = rng.uniform(arm.q_lower, arm.q_upper, size=(3000, 6)) * rng.choice([0.3, 0.6, 1.0], size=(3000, 1))
    d = CollisionScene(_CELL).link_distances(arm.capsule_segments(Q), arm.capsule_radii, T_world_object=_T_OBJECT)
    near_obstacle = Q[(d.min_distance < 0.02) & (d.min_distance > -0.05)]
    Q2 = rng.uniform(other.q_lower, other.q_upper, size=(3000, 6)) * rng.choice([0.3, 0.6, 1.0], size=(3000, 1))
    S1 = arm.capsule_segments(near_obstacle[:1])[0]
    S2 = other.capsule_segments(Q2)
    gap = np.array([capsule_pair_distances(S1, arm.capsule_radii, s, other.capsule_radii).min() for s in S2])
    return near_obstacle, Q2[(gap < 0.02) & (gap > -0.05)]


_NEAR_R1, _NEAR_R2 = _inside_pool()


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    step_scale=st.sampled_from([0.0, 0.2, 1.0, 1.0 + 1e-3]),
    holders=st.sampled_from([frozenset(), frozenset({"R1"}), frozenset({"R1", "R2"})]),
    transfer=st.booleans(),
)
def test_the_decision_only_check_decides_as_the_full_one(
    seed: int, step_scale: float, holders: frozenset[str], transfer: bool
) -> None:
    rng = np.random.default_rng(seed)
    arm = _ARMS["R1"]
    # R1 inside a margin of an obstacle or the line of sight (a random step brings it closer about half the
    # time), R2 inside a margin of R1's first such configuration or anywhere
    q_last = _NEAR_R1[0] if rng.random() < 0.3 else _NEAR_R1[rng.integers(len(_NEAR_R1))]
    reach = arm.v_max * T_C
    q_new = q_last + step_scale * rng.uniform(-1.0, 1.0, 6) * reach
    q_r2 = _NEAR_R2[rng.integers(len(_NEAR_R2))] if rng.random() < 0.5 else rng.uniform(arm.q_lower, arm.q_upper)
    T = _T_OBJECT
    options = {
        "q_others": {"R2": q_r2},
        "T_world_object": T,
        "holder_ids": holders,
        "transfer_ids": frozenset({"R1", "R2"}) if transfer else frozenset(),
        "v_last": (q_new - q_last) / T_C,  # moving at the step's speed: the braking path is checked too
        "log": False,
    }
    full = _FULL.check("R1", q_last, q_new, **options)  # type: ignore[arg-type]
    fast = _FAST.check("R1", q_last, q_new, report_distance=False, **options)  # type: ignore[arg-type]
    assert fast.accepted == full.accepted
    assert fast.reason == full.reason
    np.testing.assert_array_equal(fast.q_command, full.q_command)


def test_the_pools_are_inside_margins() -> None:
    """The property above exercises refusals: its configurations start inside margins."""
    assert len(_NEAR_R1) > 50
    assert len(_NEAR_R2) > 5
