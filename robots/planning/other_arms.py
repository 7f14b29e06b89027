"""The other arms as the path planners see them: their capsules fixed where the arms are now (§G)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from robots.kinematics.arm_model import ArmModel
    from robots.selection.selection_result import RobotInput

Array = npt.NDArray[np.float64]


def other_arm_capsules(
    robot_id: str, robots: Iterable[RobotInput], arms: Mapping[str, ArmModel], *, object_size_m: float
) -> dict[str, tuple[Array, Array]]:
    """Every arm but ``robot_id``: (capsule segments (c, 2, 3) [m], radii (c,) [m]) at its joints now, the
    fingers of an arm holding the object at the cube's width ``object_size_m`` [m], open otherwise."""
    others: dict[str, tuple[Array, Array]] = {}
    for o in robots:
        if o.robot_id == robot_id:
            continue
        arm = arms[o.robot_id]
        jaw = object_size_m if o.holding else None
        others[o.robot_id] = (np.asarray(arm.capsule_segments(o.q[None], jaw_width=jaw))[0], arm.capsule_radii)
    return others


__all__ = ["other_arm_capsules"]
