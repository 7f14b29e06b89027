"""Joint path planner in the pipe cell: planning time, path length, straight-line vs RRT-Connect, check rate.

Run: ``python -m benchmarks.bench_joint_path_planner``. R1 holds the cube; R2 plans around the pipe with
R1's capsules frozen (as at a handover's start). Two sets of start/goal pairs:

- ``random``: 30 pairs of random valid R2 configurations (R1 holding the cube at its initial pose);
- ``random blocked``: 30 more such pairs whose straight joint line is blocked (RRT-Connect's share);
- ``approach``: R2 from its home to the IK of each reachable, valid pre-grasp of the cube at 12 points of the
  orbit around the pipe (R1 holding it there with its first valid grasp): the handover's APPROACH leg.

Goal: median planning time well under 100 ms (budget ``max_time_s`` = 150 ms). Wall-clock times on a shared
2-core machine (the load average is printed; CPU time of this process beside it).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from config.loader import load_cell
from config.schema import CapsuleObstacle, CellConfig, CylinderObstacle
from robots.collision.collision_scene import CollisionScene
from robots.compiled import warm_up
from robots.geometry.se3 import translation
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import T_tool_object, object_grasps, pregrasp_pose
from robots.planning.joint_path_planner import JointPathPlanner

N_RANDOM = 30
ORBIT_POINTS = 12
ORBIT_RADIUS_M = 0.2
PIPE_HEIGHT_M = 0.5


@dataclass(frozen=True)
class Case:
    q_start: np.ndarray
    q_goal: np.ndarray
    others: dict[str, tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Outcome:
    straight: bool
    found: bool
    wall_s: float
    cpu_s: float
    length_ratio: float  # path length / straight-line length
    waypoints: int
    configs: int


def _holding(
    cell: CellConfig, r1: ArmModel, T_world_object: np.ndarray
) -> tuple[int, tuple[np.ndarray, np.ndarray]] | None:
    """R1's capsules holding the cube at T_world_object with its first reachable grasp, or None."""
    grasps = object_grasps(cell.object)
    q_ref = np.array(cell.robots[0].home_q)
    for g in range(len(grasps)):
        sol = r1.ik(T_world_object, T_tool_object(grasps[g]), q_ref)
        if sol.reachable[0]:
            q = sol.q[0]
            return g, (r1.capsule_segments(q[None], jaw_width=cell.object.size)[0], r1.capsule_radii)
    return None


def _cases(
    cell: CellConfig, arms: dict[str, ArmModel], planner_for: Callable[..., JointPathPlanner]
) -> dict[str, list[Case]]:
    r1, r2 = arms["R1"], arms["R2"]
    rng = np.random.default_rng(1)
    grasps = object_grasps(cell.object)
    home = np.array(cell.robots[1].home_q)
    p0 = cell.object.initial_pose.position
    held = _holding(cell, r1, translation(*p0))
    assert held is not None
    others = {"R1": held[1]}
    check = planner_for(1).checker(others=others)
    random_cases: list[Case] = []
    blocked_cases: list[Case] = []
    while len(random_cases) < N_RANDOM or len(blocked_cases) < N_RANDOM:
        Q = rng.uniform(r2.q_lower, r2.q_upper, (2, 6))
        if not np.all(check.valid(Q)):
            continue
        if len(random_cases) < N_RANDOM:
            random_cases.append(Case(Q[0], Q[1], others))
        elif not check.edges_valid(Q[:1], Q[1:])[0]:
            blocked_cases.append(Case(Q[0], Q[1], others))
    approach: list[Case] = []
    for theta in np.linspace(0.0, 2.0 * np.pi, ORBIT_POINTS, endpoint=False):
        T = translation(0.0, -ORBIT_RADIUS_M * np.sin(theta), PIPE_HEIGHT_M + ORBIT_RADIUS_M * np.cos(theta))
        held = _holding(cell, r1, T)
        if held is None:
            continue
        g1, caps = held
        chk = planner_for(1).checker(others={"R1": caps})
        for g in range(len(grasps)):
            if g == g1:
                continue
            T_to = T_tool_object(grasps[g])
            T_pre = pregrasp_pose(T, grasps[g], cell.object.pregrasp_standoff)
            sol = r2.ik(T_pre @ T_to, T_to, home)
            if sol.reachable[0] and chk.valid(sol.q)[0]:
                approach.append(Case(home, sol.q[0], {"R1": caps}))
    return {"random": random_cases, "random blocked": blocked_cases, "approach": approach}


def _run(planner: JointPathPlanner, case: Case) -> Outcome:
    c0, t0 = time.process_time(), time.perf_counter()
    path = planner.plan(case.q_start, case.q_goal, others=case.others)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    configs = planner.last_checker.n_checked if planner.last_checker is not None else 0
    if path is None:
        return Outcome(False, False, wall, cpu, float("nan"), 0, configs)
    straight_len = float(np.linalg.norm(case.q_goal - case.q_start))
    return Outcome(
        path.is_straight, True, wall, cpu, path.length_rad / straight_len, path.waypoints.shape[0], configs
    )


def _row(name: str, out: list[Outcome]) -> str:
    if not out:
        return f"{name:<30} {0:>4}"
    wall = np.array([o.wall_s for o in out]) * 1e3
    cpu = np.array([o.cpu_s for o in out]) * 1e3
    found = [o for o in out if o.found]
    ratio = np.array([o.length_ratio for o in found]) if found else np.array([np.nan])
    wps = np.array([o.waypoints for o in found]) if found else np.array([0])
    return (
        f"{name:<30} {len(out):>4} {100 * len(found) / len(out):>6.0f}% "
        f"{np.median(wall):>8.1f} {np.percentile(wall, 95):>8.1f} {np.median(cpu):>8.1f} "
        f"{np.median(ratio):>7.2f} {np.median(wps):>5.0f} {np.median([o.configs for o in out]):>7.0f}"
    )


def _table(planner: JointPathPlanner, cases: dict[str, list[Case]]) -> None:
    print(
        f"{'set / pairs':<30} {'n':>4} {'found':>7} {'med ms':>8} {'p95 ms':>8} {'cpu ms':>8} "
        f"{'len/str':>7} {'wps':>5} {'configs':>7}"
    )
    for name, cs in cases.items():
        out = [_run(planner, c) for c in cs]
        print(_row(f"{name}: all", out))
        print(_row(f"{name}: straight line", [o for o in out if o.straight]))
        print(_row(f"{name}: RRT-Connect", [o for o in out if not o.straight]))


def _throughput(planner: JointPathPlanner, others: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """Configurations per second of one batched check, by batch size (random R2 configurations)."""
    check = planner.checker(others=others)
    rng = np.random.default_rng(2)
    arm = planner.arm
    print(f"{'batch':>6} {'ms/call':>8} {'configs/s':>10}")
    for n in (1, 10, 30, 100, 300):
        Q = rng.uniform(arm.q_lower, arm.q_upper, (n, 6))
        check.distances(Q)
        reps = max(3, 300 // n)
        t0 = time.perf_counter()
        for _ in range(reps):
            check.distances(Q)
        dt = (time.perf_counter() - t0) / reps
        print(f"{n:>6} {dt * 1e3:>8.2f} {n / dt:>10.0f}")


def main() -> None:
    warm_up()  # compile or load every kernel first: no timing includes a compilation
    cell = load_cell("pipe")
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    scene = CollisionScene(cell)
    safety = cell.method.collision.safety_distance

    def planner_for(stride: int = 6, *, lazy: bool = True) -> JointPathPlanner:
        return JointPathPlanner(arms["R2"], scene, safety_distance=safety, coarse_stride=stride, lazy=lazy)

    cases = _cases(cell, arms, planner_for)
    default = planner_for()
    load = os.getloadavg()
    print(f"pipe cell, R2 planning with R1 holding the cube; load average {load[0]:.2f}")
    print(
        f"safety distance {safety * 1e3:.0f} mm, resolution {default.resolution_rad} rad, budget "
        f"{default.max_time_s * 1e3:.0f} ms, {default.shortcut_attempts} shortcut attempts\n"
    )
    variants = [
        ("defaults (lazy, coarse_stride 6)", default),
        ("lazy off, coarse_stride 6", planner_for(lazy=False)),
        ("lazy off, coarse_stride 1 (every edge in one call)", planner_for(1, lazy=False)),
    ]
    for title, planner in variants:
        print(title)
        _table(planner, cases)
        print()
    print("collision-check throughput (R2 vs pipe, floor and R1)")
    _throughput(default, cases["random"][0].others)

    # the pipe is a coal cylinder; as a capsule (analytic, numpy) of the same radius and length
    pipe = next(o for o in cell.obstacles if o.name == "pipe")
    assert isinstance(pipe, CylinderObstacle)
    capsule = CapsuleObstacle(name="pipe", pose=pipe.pose, radius=pipe.radius, length=pipe.length)
    cell_capsule = cell.model_copy(
        update={"obstacles": [capsule, *(o for o in cell.obstacles if o.name != "pipe")]}
    )
    scene_capsule = CollisionScene(cell_capsule)
    planner_capsule = JointPathPlanner(arms["R2"], scene_capsule, safety_distance=safety)
    print("\nthe pipe as a capsule instead of a cylinder (same radius and length; round ends at x = ±0.7 m)")
    _table(planner_capsule, {"approach": cases["approach"]})
    _throughput(planner_capsule, cases["random"][0].others)


if __name__ == "__main__":
    main()
