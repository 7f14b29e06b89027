"""What a collision capsule of an arm is: the one vocabulary every check decides by (never its name)."""

from __future__ import annotations

import enum


class CapsuleRole(enum.StrEnum):
    """The role of one capsule of :attr:`robots.kinematics.arm_model.ArmModel.capsules`."""

    BASE = "base"
    """Fixed in the world (the base link on the table): it cannot move, so it keeps no clearance."""
    LINK = "link"
    """A moving link of the arm."""
    GRIPPER_BODY = "gripper_body"
    """The gripper's body, on the flange."""
    FINGER = "finger"
    """One of the gripper's fingers, on the flange (placed at the jaw width)."""

    @property
    def moves(self) -> bool:
        """The capsule moves with the joints (every role but :attr:`BASE`)."""
        return self is not CapsuleRole.BASE

    @property
    def is_finger(self) -> bool:
        """The capsule is one of the gripper's fingers."""
        return self is CapsuleRole.FINGER

    @property
    def is_gripper(self) -> bool:
        """The capsule belongs to the gripper (body or finger)."""
        return self in (CapsuleRole.GRIPPER_BODY, CapsuleRole.FINGER)
