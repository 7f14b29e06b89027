"""The command guard: refuses what would hurt (limits, speed, NaN, obstacles, the other arm, the line of
sight) and accepts an ordinary speed-limited step."""

from __future__ import annotations

import numpy as np
import pytest

from robots.collision.collision_scene import CollisionScene
from robots.geometry.se3 import pose_inverse, translation
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import cube_grasps
from robots.planning.arm_ik import arm_ik
from robots.planning.joint_acceleration import braking_step
from robots.safety.command_guard import CommandGuard
from tests.robots.planning.two_arm_cell import object_pose, two_arm_cell

T_C = 0.018


def _setup(**cell_options: bool) -> tuple[dict[str, ArmModel], CommandGuard, np.ndarray, np.ndarray]:
    cell = two_arm_cell(**cell_options)
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    guard = CommandGuard.for_cell(cell, arms, CollisionScene(cell), comm_period_s=T_C)
    T_obj = object_pose()
    sol = arm_ik(arms["R1"], T_obj[None], pose_inverse(cube_grasps(0.06)[1]), np.zeros(6))
    assert sol.reachable[0]
    return arms, guard, sol.q[0], T_obj


def _check(guard: CommandGuard, q_last: np.ndarray, q_new: np.ndarray, T_obj: np.ndarray, q_r2: np.ndarray):
    """The step of an arm already moving at that step's speed (``v_last``: within its acceleration limits)."""
    return guard.check(
        "R1",
        q_last,
        q_new,
        q_others={"R2": q_r2},
        T_world_object=T_obj,
        holder_ids={"R1"},
        v_last=np.nan_to_num((np.asarray(q_new) - q_last) / T_C, nan=0.0, posinf=0.0, neginf=0.0),
    )


R2_AWAY = np.array([0.0, -0.5, 1.0, 0.0, 0.5, 0.0])  # folded back, far from the cube


def test_accepts_an_ordinary_step() -> None:
    arms, guard, q, T_obj = _setup(camera=True, obstacle=True)
    q_new = q + 0.5 * arms["R1"].v_max * T_C * np.array([1, -1, 1, -1, 1, -1])
    v = _check(guard, q, q_new, T_obj, R2_AWAY)
    assert v.accepted, v.reason
    np.testing.assert_array_equal(v.q_command, q_new)
    assert v.min_distance_m > guard.safety_distance


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_refuses_non_finite(bad: float) -> None:
    _, guard, q, T_obj = _setup()
    q_new = q.copy()
    q_new[2] = bad
    v = _check(guard, q, q_new, T_obj, R2_AWAY)
    assert not v.accepted
    assert "non-finite" in (v.reason or "")
    np.testing.assert_array_equal(v.q_command, q)


def test_refuses_outside_limits_even_within_speed() -> None:
    arms, guard, q, T_obj = _setup()
    arm = arms["R1"]
    q_last = q.copy()
    q_last[3] = arm.q_upper[3] - 1e-4
    q_new = q_last.copy()
    q_new[3] = arm.q_upper[3] + 1e-4
    v = _check(guard, q_last, q_new, T_obj, R2_AWAY)
    assert not v.accepted
    assert "J4" in (v.reason or "")
    assert "limits" in (v.reason or "")
    np.testing.assert_array_equal(v.q_command, q_last)


def test_refuses_over_speed() -> None:
    arms, guard, q, T_obj = _setup()
    q_new = q.copy()
    q_new[0] += arms["R1"].v_max[0] * T_C * 1.05
    v = _check(guard, q, q_new, T_obj, R2_AWAY)
    assert not v.accepted
    assert "J1" in (v.reason or "")
    assert "speed" in (v.reason or "")


def _walk_until_refused(guard: CommandGuard, arm: ArmModel, q: np.ndarray, q_goal: np.ndarray, T_obj, q_r2):
    """Step toward q_goal within speed limits; the first refusal's verdict (None if none)."""
    from robots.planning.joint_motion import joint_step

    for _ in range(400):
        q_next = joint_step(q, q_goal, arm.v_max, T_C)
        v = _check(guard, q, q_next, T_obj, q_r2)
        if not v.accepted:
            return v
        if np.allclose(q_next, q_goal):
            return None
        q = q_next
    return None


def test_refuses_into_an_obstacle() -> None:
    arms, guard, q, T_obj = _setup(obstacle=True)
    # swing J1 toward +y where the box stands beside the cube
    q_goal = q.copy()
    q_goal[0] = q[0] + 1.0
    v = _walk_until_refused(guard, arms["R1"], q, q_goal, T_obj, R2_AWAY)
    assert v is not None
    assert not v.accepted
    assert "box" in (v.reason or "")
    assert v.min_distance_m < guard.safety_distance


def test_refuses_into_the_other_arm() -> None:
    arms, guard, q, T_obj = _setup()
    # R2 waits at the pre-grasp of the cube's +y face; R1 pushing the cube toward it must be stopped
    T_tool_object_r2 = pose_inverse(cube_grasps(0.06)[2] @ translation(0.0, 0.0, -0.08))
    r2 = arm_ik(arms["R2"], T_obj[None], T_tool_object_r2, np.zeros(6))
    assert r2.reachable[0]
    q_r2 = r2.q[0]
    T_pushed = translation(0.0, 0.12, 0.0) @ T_obj
    goal = arm_ik(arms["R1"], T_pushed[None], pose_inverse(cube_grasps(0.06)[1]), q)
    assert goal.reachable[0]
    v = _walk_until_refused(guard, arms["R1"], q, goal.q[0], T_obj, q_r2)
    assert v is not None
    assert "R2" in (v.reason or "")
    assert v.min_distance_m < guard.safety_distance


def test_refuses_into_the_line_of_sight() -> None:
    arms, guard, q, T_obj = _setup(camera=True)
    # the camera looks along +y from y = −0.6: swinging J1 puts the forearm between camera and cube
    q_goal = q.copy()
    q_goal[0] = q[0] - 1.0
    v = _walk_until_refused(guard, arms["R1"], q, q_goal, T_obj, R2_AWAY)
    assert v is not None
    assert "line_of_sight" in (v.reason or "")


def test_an_arm_inside_a_margin_may_move_out_of_it() -> None:
    arms, guard, q, T_obj = _setup(camera=True)
    q_goal = q.copy()
    q_goal[0] = q[0] - 1.0
    refused = _walk_until_refused(guard, arms["R1"], q, q_goal, T_obj, R2_AWAY)
    assert refused is not None
    q_in = refused.q_command
    # push it inside the margin (as if a disturbance did), then step back the way it came
    from robots.planning.joint_motion import joint_step

    q_deeper = joint_step(q_in, q_goal, arms["R1"].v_max, T_C)
    q_back = joint_step(q_deeper, q, arms["R1"].v_max, T_C)
    v = _check(guard, q_deeper, q_back, T_obj, R2_AWAY)
    assert v.accepted, v.reason


def test_refuses_a_step_that_cuts_through_a_margin_between_clear_end_points() -> None:
    """A full-speed J1 step moves the gripper several cm (here over a 36 ms link period: 11 cm); a thin post in
    the middle of that sweep is missed by both end points but hit on the way: the guard checks the step along
    its joint line."""
    cell = two_arm_cell()
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    arm = arms["R1"]
    # leaning out, tool down, jaws radial: the fingers cross the sweep one behind the other
    q0 = np.array([0.0, 1.4, 0.1, 0.0, np.pi - 1.5, np.pi / 2])
    step = np.zeros(6)
    period = 2 * T_C
    step[0] = 0.999 * arm.v_max[0] * period  # J1 at full speed for one period
    q1 = q0 + step
    finger = next(i for i, c in enumerate(arm.capsules) if c.name == "gripper_finger_pos_y")
    p_mid = arm.capsule_segments(((q0 + q1) / 2)[None])[0, finger, 1]  # a finger tip, mid-sweep
    post = {"kind": "sphere", "name": "post", "pose": {"position": p_mid.tolist()}, "radius": 0.004}
    cell_post = cell.model_copy(
        update={
            "obstacles": [
                *cell.obstacles,
                type(cell).model_validate({**cell.model_dump(), "obstacles": [post]}).obstacles[0],
            ]
        }
    )
    guard = CommandGuard.for_cell(cell, arms, CollisionScene(cell_post), comm_period_s=period)
    scene = CollisionScene(cell_post)
    moving = [i for i, c in enumerate(arm.capsules) if c.name != "base_link"]  # the base stands on the floor
    ends = [
        scene.link_distances(
            arm.capsule_segments(q[None])[:, moving], arm.capsule_radii[moving], include_line_of_sight=False
        ).distance.min()
        for q in (q0, q1)
    ]
    assert min(ends) > cell.method.collision.safety_distance, "both end points keep the margin"
    # the arm is already moving at that speed (a step from rest to full speed is an acceleration refusal)
    v_last = step / period
    v = guard.check("R1", q0, q1, q_others={}, T_world_object=None, holder_ids=set(), v_last=v_last)
    assert not v.accepted
    assert "post" in (v.reason or "")
    assert "braking path" not in (v.reason or "")  # on the step itself
    # refused: the arm brakes from q0 along the stop checked when q0 was accepted
    np.testing.assert_array_equal(v.q_command, braking_step(q0, v_last, arm.a_max, period))


def test_a_move_of_the_object_that_brings_the_view_onto_a_still_arm_is_refused() -> None:
    """The line of sight runs camera → object: moving the object moves it, onto an arm that stands still."""
    cell = two_arm_cell(camera=True)
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    scene = CollisionScene(cell)
    guard = CommandGuard.for_cell(cell, arms, scene, comm_period_s=T_C)
    T_obj = object_pose()
    q_r2 = R2_AWAY
    seg = arms["R2"].capsule_segments(q_r2[None])  # jaws open: R2 holds nothing
    tool = arms["R2"].tool_poses(q_r2[None])[0, :3, 3]

    def view_distance(s: float) -> tuple[np.ndarray, float]:
        T = T_obj.copy()
        T[:3, 3] = T_obj[:3, 3] + s * (tool - T_obj[:3, 3])  # the object carried toward R2's gripper
        d = scene.link_distances(seg, arms["R2"].capsule_radii, T_world_object=T).distance[0]
        return T, float(d[1:].min())  # the base stands where it is mounted

    steps = np.linspace(0.0, 1.0, 201)
    d = np.array([view_distance(s)[1] for s in steps])
    assert d[0] > guard.safety_distance, "R2 starts out of the view's margin"
    k = int(np.flatnonzero(d < guard.safety_distance)[0])  # the first step inside the margin
    T_out, T_in = view_distance(steps[k - 1])[0], view_distance(steps[k])[0]
    why = guard.line_of_sight_clear_of_others(
        {"R2": q_r2}, T_world_object_from=T_out, T_world_object_to=T_in, holder_ids={"R1"}
    )
    assert why is not None
    assert "R2" in why
    assert "camera" in why
    # moving back out, or moving where the view stays clear of R2, is fine
    assert (
        guard.line_of_sight_clear_of_others(
            {"R2": q_r2}, T_world_object_from=T_in, T_world_object_to=T_out, holder_ids={"R1"}
        )
        is None
    )
    T_clear = view_distance(steps[max(0, k - 20)])[0]
    assert (
        guard.line_of_sight_clear_of_others(
            {"R2": q_r2}, T_world_object_from=T_obj, T_world_object_to=T_clear, holder_ids={"R1"}
        )
        is None
    )
