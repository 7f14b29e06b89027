"""The pneumatic parallel gripper on the flange: tool frame and collision capsules from its config.

Frames: the tool frame is the flange frame translated by ``length`` along flange z (no rotation), its origin
the TCP between the jaw tips. The jaws close along the tool's **y** axis (``JAW_CLOSING_AXIS_TOOL``); the
grasp frames of :mod:`robots.kinematics.cube_grasps` rely on it.

Collision capsules (axis end points in the flange frame, every capsule's axis parallel to flange z):

- ``gripper_body``: radius ``body_radius``, axis from the flange (z = 0) to ``body_length − body_radius``, so
  its far cap ends at ``body_length`` (the near cap reaches back into the wrist, which is the same link).
- ``gripper_finger_pos_y`` / ``gripper_finger_neg_y``: diameter ``finger_thickness``, centred at
  ``y = ±(jaw_width/2 + finger_thickness/2)`` (their inner surfaces ``jaw_width`` apart), axis from
  ``body_length`` to ``length − finger_thickness/2`` so the tips end at the TCP plane.

``jaw_width`` is ``jaw_opening`` when open; closed on the cube it is the cube's ``size``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import GripperConfig
from robots.errors import InvalidInputError
from robots.geometry.se3 import translation
from robots.kinematics.capsule_role import CapsuleRole

Array = npt.NDArray[np.float64]

JAW_CLOSING_AXIS_TOOL: Array = np.array([0.0, 1.0, 0.0])
"""Direction (3,) in the tool frame along which the two jaws move toward each other."""
JAW_CLOSING_AXIS_TOOL.flags.writeable = False


@dataclass(frozen=True)
class GripperCapsule:
    """One collision capsule of the gripper, fixed to the flange."""

    name: str
    """Capsule name (``gripper_body``, ``gripper_finger_pos_y``, ``gripper_finger_neg_y``)."""
    radius: float
    """Capsule radius [m]."""
    a_flange: tuple[float, float, float]
    """First end point of the capsule's axis in the flange frame [m]."""
    b_flange: tuple[float, float, float]
    """Second end point of the capsule's axis in the flange frame [m] (b_z ≥ a_z)."""
    role: CapsuleRole
    """:attr:`CapsuleRole.GRIPPER_BODY` or :attr:`CapsuleRole.FINGER`."""


def T_flange_tool(gripper: GripperConfig) -> Array:
    """Pose (4, 4) of the tool (TCP) in the flange frame: ``length`` [m] along flange z."""
    return translation(0.0, 0.0, gripper.length)


def check_jaw_width(gripper: GripperConfig, jaw_width: float | None) -> float:
    """``jaw_width`` [m] (``None``: ``jaw_opening``); raises InvalidInputError outside [0, jaw_opening]."""
    if jaw_width is None:
        return float(gripper.jaw_opening)
    w = float(jaw_width)
    if not np.isfinite(w) or w < 0.0 or w > gripper.jaw_opening + 1e-12:
        raise InvalidInputError("jaw_width", f"must be within [0, {gripper.jaw_opening}] m, got {jaw_width}")
    return w


def gripper_capsules(gripper: GripperConfig, *, jaw_width: float | None = None) -> tuple[GripperCapsule, ...]:
    """The body and the two finger capsules at a given jaw width [m] (default: open, ``jaw_opening``).

    Raises InvalidInputError when ``jaw_width`` is outside [0, jaw_opening] or when the body is not shorter
    than the gripper (``body_length ≥ length`` leaves no room for fingers).
    """
    if gripper.body_length >= gripper.length:
        raise InvalidInputError(
            "gripper.body_length", f"must be below gripper.length ({gripper.body_length} ≥ {gripper.length})"
        )
    w = check_jaw_width(gripper, jaw_width)
    r_body = gripper.body_radius
    body_end = max(gripper.body_length - r_body, 0.0)
    r_f = 0.5 * gripper.finger_thickness
    f_start = gripper.body_length
    f_end = max(gripper.length - r_f, f_start)
    y_f = 0.5 * w + r_f
    return (
        GripperCapsule("gripper_body", r_body, (0.0, 0.0, 0.0), (0.0, 0.0, body_end), CapsuleRole.GRIPPER_BODY),
        GripperCapsule("gripper_finger_pos_y", r_f, (0.0, y_f, f_start), (0.0, y_f, f_end), CapsuleRole.FINGER),
        GripperCapsule("gripper_finger_neg_y", r_f, (0.0, -y_f, f_start), (0.0, -y_f, f_end), CapsuleRole.FINGER),
    )
