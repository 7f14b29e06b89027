"""One selection cycle's collision queries (§III-D): CollisionScene vs a plain loop of coal calls.

The inspection-like cell: a table (box), a camera whose line of sight reaches the cube, and the other arm's
10 capsules. A cycle measures 24 configurations × 10 link capsules.
Run: ``python -m benchmarks.bench_collision``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import coal
import numpy as np

from config.schema import BoxObstacle, CameraConfig, CellConfig, Pose, RobotConfig
from robots.collision.collision_scene import CollisionScene
from robots.collision.segment_distance import capsule_distances, capsule_pair_distances
from robots.compiled import warm_up
from robots.geometry.se3 import translation

N_CONFIGS = 24
N_CAPS = 10


def _arm_like_chains(rng: np.random.Generator, n: int, base: np.ndarray) -> np.ndarray:
    """(n, 10, 2, 3) chains of capsule axes climbing from ``base`` like an arm's links [m]."""
    steps = rng.normal(size=(n, N_CAPS, 3)) * (0.08, 0.08, 0.05) + (0.0, 0.0, 0.1)
    pts = base + np.concatenate([np.zeros((n, 1, 3)), np.cumsum(steps, axis=1)], axis=1)
    return np.stack([pts[:, :-1], pts[:, 1:]], axis=2)


def _frame(seg: np.ndarray) -> coal.Transform3s:
    axis = seg[1] - seg[0]
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = helper - helper.dot(z) * z
    x /= np.linalg.norm(x)
    return coal.Transform3s(np.column_stack([x, np.cross(z, x), z]), 0.5 * (seg[0] + seg[1]))


def _per_call(fn: Callable[[], object], *, repeats: int) -> float:
    """Median wall time of one call [ms]."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main() -> None:
    warm_up()  # compile or load every kernel first: no timing includes a compilation
    rng = np.random.default_rng(0)
    cell = CellConfig(
        name="inspection-bench",
        robots=[RobotConfig(id="R1"), RobotConfig(id="R2", base=Pose(position=(0.0, 0.9, 0.0)))],
        obstacles=[BoxObstacle(name="table", pose=Pose(position=(0.4, 0.45, -0.05)), size=(1.6, 1.5, 0.1))],
        camera=CameraConfig(pose=Pose(position=(1.2, 0.45, 0.6), orientation=(0.7071068, 0.0, -0.7071068, 0.0))),
    )
    scene = CollisionScene(cell)
    S = _arm_like_chains(rng, N_CONFIGS, np.array([0.0, 0.0, 0.05]))
    radii = np.linspace(0.08, 0.02, N_CAPS)
    S_other = _arm_like_chains(rng, 1, np.array([0.0, 0.9, 0.05]))[0]
    r_other = radii.copy()
    T_world_object = translation(0.45, 0.45, 0.55)
    others = {"R2": (S_other, r_other)}

    def scene_cycle() -> object:
        return scene.link_distances(S, radii, T_world_object=T_world_object, others=others)

    # Baseline: every pair as one coal call (fresh capsules built once, transforms per link).
    los = scene.line_of_sight_segments(T_world_object)
    assert cell.camera is not None
    table = scene.obstacle("table")
    targets = [(table.geometry, table.transform)]
    los_len = float(np.linalg.norm(los[1] - los[0]))
    targets.append((coal.Capsule(cell.camera.line_of_sight_radius, los_len), _frame(los)))
    targets += [
        (coal.Capsule(float(r), float(np.linalg.norm(s[1] - s[0]))), _frame(s))
        for s, r in zip(S_other, r_other, strict=True)
    ]
    links = [
        [(coal.Capsule(float(radii[j]), float(np.linalg.norm(S[i, j, 1] - S[i, j, 0]))), _frame(S[i, j]))
         for j in range(N_CAPS)]
        for i in range(N_CONFIGS)
    ]  # fmt: skip
    req, res = coal.DistanceRequest(), coal.DistanceResult()

    def coal_loop(targets_: list[tuple[coal.CollisionGeometry, coal.Transform3s]]) -> np.ndarray:
        out = np.empty((N_CONFIGS, N_CAPS))
        for i in range(N_CONFIGS):
            for j in range(N_CAPS):
                g, tf = links[i][j]
                best = np.inf
                for g2, tf2 in targets_:
                    res.clear()
                    d = coal.distance(g, tf, g2, tf2, req, res)
                    if d < best:
                        best = d
                        witness = (res.getNearestPoint1(), res.getNearestPoint2())  # as the scene does
                        del witness
                out[i, j] = best
        return out

    G = np.concatenate([los[None], S_other])  # the analytic part: LOS + other arm
    R = np.concatenate([[cell.camera.line_of_sight_radius], r_other])

    def analytic_batched() -> object:
        return capsule_distances(S[:, :, None], radii[None, :, None], G[None, None], R[None, None])

    S_arm = S[0]  # one configuration of the arm against the other arm: the command guard's arm-arm query

    def guard_arm_pairs() -> object:
        return capsule_pair_distances(S_arm, radii, S_other, r_other)

    # Same answers (GJK tolerance) before timing anything.
    ours = scene_cycle()
    ref = coal_loop(targets)
    err = float(np.abs(np.where(ref > 0, ours.distance - ref, 0.0)).max())  # type: ignore[attr-defined]

    repeats = 200
    rows = [
        ("CollisionScene.link_distances, full cycle", _per_call(scene_cycle, repeats=repeats), 2880),
        ("plain loop of coal.distance, full cycle", _per_call(lambda: coal_loop(targets), repeats=50), 2880),
        ("analytic part batched (LOS + other arm)", _per_call(analytic_batched, repeats=repeats), 240 * 11),
        ("analytic part as coal loop", _per_call(lambda: coal_loop(targets[1:]), repeats=50), 240 * 11),
        ("guard's capsule_pair_distances, arm vs arm", _per_call(guard_arm_pairs, repeats=repeats), N_CAPS**2),
        ("coal part only (table), scene", _per_call(
            lambda: scene.link_distances(S, radii, include_line_of_sight=False), repeats=repeats), 240),
    ]  # fmt: skip
    print(f"{N_CONFIGS} configurations x {N_CAPS} capsules; table box + camera LOS + other arm (10 capsules)")
    print(f"max |scene - coal loop| over separated pairs: {err:.2e} m")
    print(f"{'query':48s} {'ms/call':>9s} {'pairs':>6s} {'us/pair':>8s}")
    for name, ms, pairs in rows:
        print(f"{name:48s} {ms:9.3f} {pairs:6d} {1e3 * ms / pairs:8.3f}")


if __name__ == "__main__":
    main()
