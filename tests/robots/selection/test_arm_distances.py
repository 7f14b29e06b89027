"""arm_clearances: the evaluator's per-link nearest arm and margins, against the numpy assembly it replaced."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.collision.segment_distance import capsule_surface_distances
from robots.selection.arm_distances import arm_clearances

SAFETY, HANDOVER = 0.05, 0.01


def _numpy_reference(
    S: np.ndarray,
    radii: np.ndarray,
    O: np.ndarray,  # noqa: E741
    o_rad: np.ndarray,
    col_robot: np.ndarray,
    n_b: int,
    row_robot: np.ndarray,
    scene_d: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(clearance, raw distance, nearest robot or −1) as selection.candidate_distances computed them with numpy."""
    X = capsule_surface_distances(S[:, :, None], radii[None, :, None], O[None, None], o_rad[None, None, :])
    X = np.where((row_robot[:, None] == col_robot[None, :])[:, None, :], np.inf, X)
    k_body = np.argmin(X[..., :n_b], axis=2)
    body_d = np.take_along_axis(X[..., :n_b], k_body[..., None], axis=2)[..., 0]
    use_body = body_d < scene_d
    ld = np.where(use_body, body_d, scene_d)
    who = np.where(use_body, col_robot[k_body], -1)
    dist = ld - SAFETY
    k_grip = np.argmin(X[..., n_b:], axis=2)
    cd = np.take_along_axis(X[..., n_b:], k_grip[..., None], axis=2)[..., 0]
    dist = np.minimum(dist, cd - HANDOVER)
    raw = np.minimum(ld, cd)
    who = np.where(cd < ld, col_robot[n_b + k_grip], who)
    return dist, raw, who


def _chains(rng: np.random.Generator, shape: tuple[int, ...], base: np.ndarray) -> np.ndarray:
    """(*shape, 2, 3) capsule axes scattered around ``base`` [m]."""
    a = base + rng.uniform(-0.4, 0.4, (*shape, 3))
    return np.stack([a, a + rng.normal(scale=0.15, size=(*shape, 3))], axis=-2)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_robots=st.integers(1, 4), n=st.integers(1, 6), c=st.integers(1, 5))
def test_equals_the_numpy_assembly(seed: int, n_robots: int, n: int, c: int) -> None:
    rng = np.random.default_rng(seed)
    nb, ng = 4, 2  # body and gripper capsules per robot
    bodies = [_chains(rng, (nb,), np.array([0.0, 0.6 * i, 0.3])) for i in range(n_robots)]
    grips = [_chains(rng, (ng,), np.array([0.0, 0.6 * i, 0.6])) for i in range(n_robots)]
    O = np.concatenate(bodies + grips)  # noqa: E741
    o_rad = rng.uniform(0.0, 0.08, size=(O.shape[0],))
    col_robot = np.concatenate(
        [np.full(nb, i) for i in range(n_robots)] + [np.full(ng, i) for i in range(n_robots)]
    )
    row_robot = rng.integers(0, n_robots, n)
    S = _chains(rng, (n, c), np.array([0.0, 0.3, 0.4]))
    radii = rng.uniform(0.0, 0.08, size=c)
    scene_d = rng.uniform(-0.05, 0.6, (n, c))
    scene_d[rng.uniform(size=(n, c)) < 0.1] = np.inf  # nothing in the scene near some links
    others = np.flatnonzero(col_robot[: nb * n_robots] != row_robot[0])
    if others.size and rng.uniform() < 0.5:  # an exact tie between an arm's body and the scene: the scene's
        scene_d[0, 0] = capsule_surface_distances(S[0, 0], radii[0], O[others], o_rad[others]).min()
    got = arm_clearances(
        S,
        radii,
        O,
        o_rad,
        col_robot,
        nb * n_robots,
        row_robot,
        scene_d,
        safety_distance=SAFETY,
        handover_safety_distance=HANDOVER,
    )
    dist, raw, who = _numpy_reference(S, radii, O, o_rad, col_robot, nb * n_robots, row_robot, scene_d)
    np.testing.assert_array_equal(got.clearance, dist)
    np.testing.assert_array_equal(got.distance, raw)
    np.testing.assert_array_equal(got.nearest_robot, who)
    np.testing.assert_array_equal(got.min_distance, raw.min(axis=1))
    np.testing.assert_array_equal(got.nearest_link, np.argmin(raw, axis=1))
    assert np.all(got.nearest_robot != row_robot[:, None])  # a robot is never its own obstacle


def test_gripper_pairs_use_the_handover_margin() -> None:
    link = np.array([[[[0.0, 0.0, 0.0], [0.0, 0.0, 0.1]]]])  # one configuration, one link, robot 0
    body = link[0] + np.array([0.3, 0.0, 0.0])  # robot 1's body 0.3 m away
    grip = link[0] + np.array([0.04, 0.0, 0.0])  # robot 1's gripper 0.04 m away
    got = arm_clearances(
        link,
        np.array([0.0]),
        np.concatenate([body, grip]),
        np.zeros(2),
        np.array([1, 1]),
        1,
        np.array([0]),
        np.array([[1.0]]),
        safety_distance=SAFETY,
        handover_safety_distance=HANDOVER,
    )
    assert got.clearance[0, 0] == pytest.approx(0.04 - HANDOVER)  # inside the safety margin, not the handover's
    assert got.distance[0, 0] == pytest.approx(0.04)
    assert got.nearest_robot[0, 0] == 1


def test_bad_shapes_are_refused() -> None:
    seg = np.zeros((1, 1, 2, 3))
    with pytest.raises(ValueError, match="scene_distance"):
        arm_clearances(
            seg,
            np.zeros(1),
            np.zeros((1, 2, 3)),
            np.zeros(1),
            np.zeros(1, dtype=np.int64),
            1,
            np.zeros(1, dtype=np.int64),
            np.zeros((2, 1)),
            safety_distance=SAFETY,
            handover_safety_distance=HANDOVER,
        )
