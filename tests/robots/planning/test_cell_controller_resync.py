"""CellController.resync: an arm whose commands were not delivered continues from its measured joints."""

from __future__ import annotations

import numpy as np
import pytest

from robots.collision.collision_scene import CollisionScene
from robots.kinematics.arm_model import ArmModel
from robots.planning.cell_controller import CellController, ControllerError
from tests.robots.planning.two_arm_cell import object_pose, two_arm_cell


@pytest.fixture(scope="module")
def controller_parts():
    cell = two_arm_cell()
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    return cell, arms, CollisionScene(cell)


def test_the_next_command_starts_from_the_measured_joints(controller_parts) -> None:
    cell, arms, scene = controller_parts
    c = CellController(cell, arms, scene)
    grippers = {"R1": "closed", "R2": "open"}
    q = dict(c.initial_q)
    c.tick(0.0, q, grippers, object_pose())
    q_real = q["R2"] + np.array([0.05, -0.04, 0.03, 0.0, 0.02, 0.0])  # R2 stopped elsewhere than planned
    c.resync("R2", q_real)
    out = c.tick(0.018, q, grippers, object_pose())
    step = np.abs(out.commands["R2"] - q_real)
    assert np.all(step <= arms["R2"].v_max * cell.method.timing.comm_period_s + 1e-9)


def test_resyncing_the_holder_moves_the_object_with_it(controller_parts) -> None:
    cell, arms, scene = controller_parts
    c = CellController(cell, arms, scene)
    q = dict(c.initial_q)
    c.tick(0.0, q, {"R1": "closed", "R2": "open"}, object_pose())
    q_real = q["R1"] + np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    c.resync("R1", q_real)
    T_expected = arms["R1"].object_pose(q_real, np.linalg.inv(c.T_object_tool[c.grasp["R1"]]))
    np.testing.assert_allclose(c.T_world_object, T_expected, atol=1e-9)


def test_bad_input_changes_nothing(controller_parts) -> None:
    cell, arms, scene = controller_parts
    c = CellController(cell, arms, scene)
    before = c.T_world_object.copy()
    with pytest.raises(ControllerError):
        c.resync("R9", np.zeros(6))
    with pytest.raises(ControllerError):
        c.resync("R1", np.full(6, np.nan))
    np.testing.assert_array_equal(c.T_world_object, before)
