"""The culled coal pass (``robots.collision.coal_bounds``: lower bounds, nearest first, exact boxes) gives what
measuring every coal pair gives: per link the same distance, nearest obstacle and witness points, on random
configurations of both shipped cells (their tables, camera body and stand, the pipe and the floor)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from config.loader import load_cell
from robots.collision.collision_scene import CollisionScene, LinkDistances
from robots.kinematics.arm_model import ArmModel

_CELLS = {name: load_cell(name) for name in ("inspection", "pipe")}
_SCENES = {name: (CollisionScene(cell), CollisionScene(cell)) for name, cell in _CELLS.items()}
for _, _unculled in _SCENES.values():
    _unculled._cull = False  # every coal pair that is not an exact box measured: the reference
_ARMS = {name: [ArmModel(r, cell.gripper) for r in cell.robots] for name, cell in _CELLS.items()}


def _assert_same(culled: LinkDistances, full: LinkDistances) -> None:
    np.testing.assert_array_equal(culled.nearest, full.nearest)
    np.testing.assert_array_equal(culled.distance, full.distance)
    np.testing.assert_array_equal(culled.point_on_link, full.point_on_link)
    np.testing.assert_array_equal(culled.point_on_obstacle, full.point_on_obstacle)


@settings(max_examples=40, deadline=None)
@given(
    cell=st.sampled_from(sorted(_CELLS)),
    seed=st.integers(0, 2**31 - 1),
    spread=st.sampled_from([0.3, 1.0]),
    with_other=st.booleans(),
    closed=st.booleans(),
)
def test_culled_query_equals_the_unculled_one(
    cell: str, seed: int, spread: float, with_other: bool, closed: bool
) -> None:
    rng = np.random.default_rng(seed)
    arm, other = _ARMS[cell]
    home = np.array(_CELLS[cell].robots[0].home_q)
    # around home (links near the object, the camera and the pipe) or anywhere in the limits (the table)
    Q = np.clip(
        home + spread * rng.uniform(arm.q_lower - home, arm.q_upper - home, size=(8, 6)), arm.q_lower, arm.q_upper
    )
    S, r = arm.capsule_segments(Q, jaw_width=_CELLS[cell].object.size if closed else None), arm.capsule_radii
    T = np.eye(4)
    T[:3, 3] = np.array(_CELLS[cell].object.initial_pose.position) + rng.uniform(-0.15, 0.15, 3)
    options: dict[str, object] = {"T_world_object": T, "exclude_links_from_los": [len(r) - 2, len(r) - 1]}
    if with_other:
        q_other = np.array(_CELLS[cell].robots[1].home_q) + rng.normal(0.0, 0.3, 6)
        options["others"] = {"R2": (other.capsule_segments(q_other[None])[0], other.capsule_radii)}
    culled_scene, full_scene = _SCENES[cell]
    culled = culled_scene.link_distances(S, r, **options)  # type: ignore[arg-type]
    full = full_scene.link_distances(S, r, **options)  # type: ignore[arg-type]
    _assert_same(culled, full)


def test_coal_obstacles_are_the_nearest_of_some_links() -> None:
    """Over random configurations two coal obstacles of each cell are some links' nearest: the culled pass is
    exercised where it decides something (and agrees there)."""
    rng = np.random.default_rng(7)
    for cell, (culled_scene, full_scene) in _SCENES.items():
        arm = _ARMS[cell][0]
        coal_names = {o.name for o in culled_scene.obstacles if not o.analytic}
        Q = rng.uniform(arm.q_lower, arm.q_upper, size=(200, 6))
        S, r = arm.capsule_segments(Q), arm.capsule_radii
        culled = culled_scene.link_distances(S, r, include_line_of_sight=False)
        full = full_scene.link_distances(S, r, include_line_of_sight=False)
        _assert_same(culled, full)
        assert len(coal_names & set(culled.nearest.ravel().tolist())) >= 2, (cell, coal_names)
