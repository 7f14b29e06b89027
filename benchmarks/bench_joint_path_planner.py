"""Joint path planner in the pipe cell: planning time, path length, straight-line vs RRT-Connect, check rate.

Run: ``python -m benchmarks.bench_joint_path_planner``. R1 holds the cube; R2 plans around the pipe with
R1's capsules frozen (as at a handover's start). Two sets of start/goal pairs:

- ``random``: 30 pairs of random valid R2 configurations (R1 holding the cube at its initial pose);
- ``approach``: R2 from its home to the IK of each reachable, valid pre-grasp of the cube at 12 points of the
  orbit around the pipe (R1 holding it there with its first valid grasp): the handover's APPROACH leg.

Goal: median planning time well under 100 ms (budget ``max_time_s`` = 150 ms). Wall-clock times on a shared
2-core machine (the load average is printed; CPU time of this process beside it).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from config.loader import load_cell
from robots.collision.collision_scene import CollisionScene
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


def _holding(cell, r1: ArmModel, T_world_object: np.ndarray):  # type: ignore[no-untyped-def]
    """R1's capsules holding the cube at T_world_object with its first reachable grasp, or None."""
    grasps = object_grasps(cell.object)
    q_ref = np.array(cell.robots[0].home_q)
    for g in range(len(grasps)):
        sol = r1.ik(T_world_object, T_tool_object(grasps[g]), q_ref)
        if sol.reachable[0]:
            q = sol.q[0]
            return g, (r1.capsule_segments(q[None], jaw_width=cell.object.size)[0], r1.capsule_radii)
    return None


def _cases(cell, arms, planner_for) -> dict[str, list[Case]]:  # type: ignore[no-untyped-def]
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
    while len(random_cases) < N_RANDOM:
        Q = rng.uniform(r2.q_lower, r2.q_upper, (2, 6))
        if np.all(check.valid(Q)):
            random_cases.append(Case(Q[0], Q[1], others))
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
    return {"random": random_cases, "approach": approach}


def _run(planner: JointPathPlanner, case: Case) -> Outcome:
    c0, t0 = time.process_time(), time.perf_counter()
    path = planner.plan(case.q_start, case.q_goal, others=case.others)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    configs = planner.last_checker.n_checked if planner.last_checker is not None else 0
    if path is None:
        return Outcome(False, False, wall, cpu, float("nan"), 0, configs)
    straight_len = float(np.linalg.norm(case.q_goal - case.q_start))
    return Outcome(path.is_straight, True, wall, cpu, path.length_rad / straight_len, path.waypoints.shape[0], configs)


def _row(name: str, out: list[Outcome]) -> str:
    if not out:
        return f"{name:<26} {0:>4}"
    wall = np.array([o.wall_s for o in out]) * 1e3
    cpu = np.array([o.cpu_s for o in out]) * 1e3
    found = [o for o in out if o.found]
    ratio = np.array([o.length_ratio for o in found]) if found else np.array([np.nan])
    wps = np.array([o.waypoints for o in found]) if found else np.array([0])
    return (
        f"{name:<26} {len(out):>4} {100 * len(found) / len(out):>6.0f}% "
        f"{np.median(wall):>8.1f} {np.percentile(wall, 95):>8.1f} {np.median(cpu):>8.1f} "
        f"{np.median(ratio):>7.2f} {np.median(wps):>5.0f} {np.median([o.configs for o in out]):>7.0f}"
    )


def main() -> None:
    cell = load_cell("pipe")
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    scene = CollisionScene(cell)
    safety = cell.method.collision.safety_distance

    def planner_for(stride: int) -> JointPathPlanner:
        return JointPathPlanner(arms["R2"], scene, safety_distance=safety, coarse_stride=stride)

    cases = _cases(cell, arms, planner_for)
    load = os.getloadavg()
    print(f"pipe cell, R2 planning with R1 holding the cube; load average {load[0]:.2f}")
    print(f"safety distance {safety * 1e3:.0f} mm, resolution 0.03 rad, budget 150 ms, 30 shortcut attempts\n")
    header = (
        f"{'set / pairs':<26} {'n':>4} {'found':>7} {'med ms':>8} {'p95 ms':>8} {'cpu ms':>8} "
        f"{'len/str':>7} {'wps':>5} {'configs':>7}"
    )
    for stride in (4, 1):
        print(f"coarse_stride = {stride}" + ("  (default)" if stride == 4 else "  (every edge in one call)"))
        print(header)
        planner = planner_for(stride)
        for name, cs in cases.items():
            out = [_run(planner, c) for c in cs]
            straight = [o for o in out if o.straight]
            rrt = [o for o in out if not o.straight]
            print(_row(f"{name}: all", out))
            print(_row(f"{name}: straight line", straight))
            print(_row(f"{name}: RRT-Connect", rrt))
        print()

    # collision-check throughput: configurations per second of one batched check, by batch size
    check = planner_for(1).checker(others=cases["random"][0].others)
    rng = np.random.default_rng(2)
    r2 = arms["R2"]
    print(f"{'batch':>6} {'ms/call':>8} {'configs/s':>10}")
    for n in (1, 10, 30, 100, 300):
        Q = rng.uniform(r2.q_lower, r2.q_upper, (n, 6))
        check.distances(Q)
        reps = max(3, 300 // n)
        t0 = time.perf_counter()
        for _ in range(reps):
            check.distances(Q)
        dt = (time.perf_counter() - t0) / reps
        print(f"{n:>6} {dt * 1e3:>8.2f} {n / dt:>10.0f}")


if __name__ == "__main__":
    main()
