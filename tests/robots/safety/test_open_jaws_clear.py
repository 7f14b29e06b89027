"""The guard's release check: a gripper may open only where its open fingers stay outside every margin."""

from __future__ import annotations

import numpy as np

from config.loader import load_cell
from robots.collision.collision_scene import CollisionScene
from robots.kinematics.arm_model import ArmModel
from robots.planning.cell_controller import CellController
from robots.safety.command_guard import CommandGuard


def _guard_and_controller() -> tuple[CommandGuard, CellController, dict[str, ArmModel], CollisionScene]:
    cell = load_cell("inspection")
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    scene = CollisionScene(cell)
    ctrl = CellController(cell, arms, scene)
    return ctrl.guard, ctrl, arms, scene


def _open_finger_distance(arms: dict[str, ArmModel], scene: CollisionScene, rid: str, q: np.ndarray, T) -> float:
    arm = arms[rid]
    moving = [i for i, c in enumerate(arm.capsules) if c.name != "base_link"]
    seg = arm.capsule_segments(q[None], jaw_width=None)[:, moving]
    return float(scene.link_distances(seg, arm.capsule_radii[moving], T_world_object=T).distance.min())


def test_the_holder_at_its_initial_grasp_may_open_and_the_answer_matches_an_independent_check() -> None:
    guard, ctrl, arms, scene = _guard_and_controller()
    q = ctrl.initial_q["R1"]
    T = ctrl.T_world_object
    d = _open_finger_distance(arms, scene, "R1", q, T)
    assert (guard.open_jaws_clear("R1", q, T_world_object=T) is None) == (d >= 0.02)


def test_open_fingers_in_the_line_of_sight_block_the_release() -> None:
    """The holder's fingers are excluded from the line of sight while closed on the cube; turned toward the
    camera they would be inside it once open."""
    guard, ctrl, arms, scene = _guard_and_controller()
    q = ctrl.initial_q["R1"].copy()
    T = ctrl.T_world_object
    found = None
    for j6 in np.linspace(-3.0, 3.0, 61):  # roll the gripper about its axis until a finger points at the camera
        q[5] = j6
        if _open_finger_distance(arms, scene, "R1", q, T) < 0.02:
            found = q.copy()
            break
    assert found is not None
    reason = guard.open_jaws_clear("R1", found, T_world_object=T)
    assert reason is not None
    assert "line_of_sight" in reason
