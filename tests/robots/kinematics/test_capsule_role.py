"""Every capsule of an arm carries its role; the checks decide by it (the names are for people)."""

from __future__ import annotations

from config.loader import load_cell
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.capsule_role import CapsuleRole


def test_the_rx60_capsules_have_the_roles_their_links_give_them() -> None:
    cell = load_cell("inspection")
    arm = ArmModel(cell.robots[0], cell.gripper)
    roles = {c.name: c.role for c in arm.capsules}
    assert roles == {
        "base_link": CapsuleRole.BASE,
        **{f"link_{i}": CapsuleRole.LINK for i in range(1, 7)},
        "gripper_body": CapsuleRole.GRIPPER_BODY,
        "gripper_finger_pos_y": CapsuleRole.FINGER,
        "gripper_finger_neg_y": CapsuleRole.FINGER,
    }
    assert [c.role.moves for c in arm.capsules] == [c.name != "base_link" for c in arm.capsules]
    assert [c.role.is_gripper for c in arm.capsules] == [c.name.startswith("gripper_") for c in arm.capsules]
