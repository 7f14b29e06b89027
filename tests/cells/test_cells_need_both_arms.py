"""The shipped cells are tasks that the pair of arms can do and neither arm can do alone.

A pose of the task is *feasible* for an arm with a grasp when the arm's IK reaches it within the joint limits and
every moving link stays clear (by the safety distance) of the obstacles and the camera's line of sight. One arm
can only carry the task along a run of poses feasible with ONE grasp (changing grasps needs the other arm).
The pair can carry it when the runs of the two arms chain around the task with handover windows (poses where
both the outgoing and the incoming arm are feasible) of at least a few selection periods.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from config.loader import load_cell
from config.schema import CellConfig
from robots.collision.collision_scene import CollisionScene
from robots.geometry.se3 import pose_inverse, pose_matrix, quat_exp, quat_multiply
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import cube_grasps

BoolArray = npt.NDArray[np.bool_]


def feasible(cell: CellConfig, T_path: npt.NDArray[np.float64]) -> dict[str, BoolArray]:
    """(6, n) per arm: the arm can hold the object at each pose of the path with each grasp."""
    scene = CollisionScene(cell)
    T_tool_object = pose_inverse(cube_grasps(cell.object.size, cell.object.grasp_depth))
    out = {}
    for robot in cell.robots:
        arm = ArmModel(robot, cell.gripper)
        moving = [i for i, c in enumerate(arm.capsules) if c.name != "base_link"]
        fingers = [moving.index(i) for i, c in enumerate(arm.capsules) if c.name.startswith("gripper_finger")]
        rows = []
        for g in range(6):
            ik = arm.ik(T_path, T_tool_object[g], np.asarray(robot.home_q))
            q = np.where(ik.reachable[:, None], ik.q, 0.0)
            segments = arm.capsule_segments(q, jaw_width=cell.object.size)[:, moving]
            d = scene.link_distances(
                segments, arm.capsule_radii[moving], T_world_object=T_path, exclude_links_from_los=fingers
            ).min_distance
            rows.append(ik.reachable & (d > cell.method.collision.safety_distance))
        out[robot.id] = np.array(rows)
    return out


def longest_single_grasp_run(ok: BoolArray, *, cyclic: bool) -> int:
    """Longest run of consecutive feasible poses with one grasp (rows: grasps)."""
    best = 0
    for row in ok:
        r = np.concatenate([row, row]) if cyclic else row
        run = 0
        for v in r:
            run = run + 1 if v else 0
            best = max(best, run)
    return min(best, ok.shape[1])


def pair_can_chain(ok: dict[str, BoolArray], *, window: int, cyclic: bool) -> bool:
    """Walk the path: hold with one (arm, grasp) until it fails; before that, a window of `window` poses where
    the other arm is feasible with one grasp must exist. Greedy over both starting arms."""
    ids = list(ok)
    n = next(iter(ok.values())).shape[1]
    length = 2 * n if cyclic else n  # two turns for a cyclic task

    def f(rid: str, g: int, i: int) -> bool:
        return bool(ok[rid][g, i % n])

    for start in ids:
        for g0 in range(6):
            if not f(start, g0, 0):
                continue
            rid, g, i = start, g0, 0
            while True:
                j = i
                while j < length and f(rid, g, j):
                    j += 1
                if j >= length:
                    return True
                other = ids[1 - ids.index(rid)]
                # incoming grasp feasible over a window ending where the holder fails, reaching the furthest
                best = None
                for h in range(6):
                    if all(f(other, h, t) for t in range(max(i, j - window), j)):
                        end = j
                        while end < length and f(other, h, end):
                            end += 1
                        if best is None or end > best[1]:
                            best = (h, end)
                if best is None or best[1] <= j:
                    break
                rid, g, i = other, best[0], j - window
            # try the next start
    return False


def pipe_orbit(cell: CellConfig, n: int = 72) -> npt.NDArray[np.float64]:
    """The pipe demo's path: the object orbits the pipe's axis over the top first, keeping its orientation."""
    pipe = next(o for o in cell.obstacles if o.name == "pipe")
    c = np.asarray(pipe.pose.position)
    p0 = np.asarray(cell.object.initial_pose.position)
    r0 = p0 - c
    axis = np.array([1.0, 0.0, 0.0])
    angles = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    # rotating r0 about −x moves a point on the −y side upward first
    R = np.stack([pose_matrix(np.zeros(3), quat_exp(-a * axis))[:3, :3] for a in angles])
    P = c + R @ r0
    return pose_matrix(P, np.broadcast_to(cell.object.initial_pose.orientation, (n, 4)))


def inspection_sweep(cell: CellConfig, n: int = 37) -> npt.NDArray[np.float64]:
    """The inspection demo's path: the cube turns about world z from −90° to +90° in front of the camera."""
    q0 = np.asarray(cell.object.initial_pose.orientation)
    angles = np.linspace(-np.pi / 2, np.pi / 2, n)
    quats = quat_multiply(quat_exp(np.outer(angles, [0.0, 0.0, 1.0])), q0)
    return pose_matrix(np.broadcast_to(cell.object.initial_pose.position, (n, 3)), quats)


@pytest.mark.parametrize(
    ("name", "path", "cyclic", "window"),
    [("pipe", pipe_orbit, True, 6), ("inspection", inspection_sweep, False, 3)],
)
def test_the_pair_can_do_the_task_and_neither_arm_alone(name, path, cyclic, window) -> None:
    cell = load_cell(name)
    T_path = path(cell)
    ok = feasible(cell, T_path)
    n = T_path.shape[0]
    for rid, rows in ok.items():
        assert longest_single_grasp_run(rows, cyclic=cyclic) < n, f"{rid} alone could do the whole {name} task"
    assert pair_can_chain(ok, window=window, cyclic=cyclic), f"the pair cannot chain the {name} task"


def test_the_object_starts_where_its_holder_can_hold_it() -> None:
    for name in ("pipe", "inspection"):
        cell = load_cell(name)
        T0 = pose_matrix(cell.object.initial_pose.position, cell.object.initial_pose.orientation)[None]
        ok = feasible(cell, T0)
        holder = cell.object.initial_holder or cell.robots[0].id
        assert ok[holder][:, 0].any(), f"{name}: {holder} cannot hold the object at its initial pose"
