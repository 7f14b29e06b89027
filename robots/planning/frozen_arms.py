"""The other arms as the planner sees them: their capsules frozen where they are commanded (§G).

A path is planned against the other arms standing still at their current commands; the command guard checks
them the same way each tick, with the fingers of an arm that holds the object at the cube's width. This
builds the ``others`` argument of :meth:`robots.planning.joint_path_planner.JointPathPlanner.plan` so that
both see the same capsules.
"""

from __future__ import annotations

from collections.abc import Mapping, Set
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from robots.errors import InvalidInputError

if TYPE_CHECKING:
    from robots.kinematics.arm_model import ArmModel
    from robots.selection.selection_result import EvaluationInput

Array = npt.NDArray[np.float64]


def frozen_arm_capsules(
    arms: Mapping[str, ArmModel],
    q_commands: Mapping[str, npt.ArrayLike],
    *,
    planned_id: str,
    holder_ids: Set[str] = frozenset(),
    object_size: float | None = None,
) -> dict[str, tuple[Array, Array]]:
    """The capsules of every arm but ``planned_id``, by robot id: (segments (c, 2, 3) [m], radii (c,) [m]).

    Args:
        arms: the cell's arm models by robot id.
        q_commands: (6,) each arm's current command [rad]; arms missing here are left out (as the guard does).
        planned_id: the arm being planned (left out).
        holder_ids: arms holding the object: their fingers are at ``object_size`` (the guard's convention).
        object_size: the cube's edge [m] (None: every gripper at its opening).
    """
    if planned_id not in arms:
        raise InvalidInputError("planned_id", f"unknown robot {planned_id!r}; the cell has {sorted(arms)}")
    out: dict[str, tuple[Array, Array]] = {}
    for rid, q_like in q_commands.items():
        if rid == planned_id or rid not in arms:
            continue
        q = np.asarray(q_like, dtype=np.float64)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise InvalidInputError(f"q_commands[{rid!r}]", f"expected 6 finite joints [rad], got {q}")
        jaw = object_size if rid in holder_ids else None
        segments = np.asarray(arms[rid].capsule_segments(q[None], jaw_width=jaw), dtype=np.float64)[0]
        out[rid] = (segments, np.asarray(arms[rid].capsule_radii, dtype=np.float64))
    return out


def frozen_arms_of_cycle(
    arms: Mapping[str, ArmModel], inp: EvaluationInput, *, planned_id: str, object_size: float | None
) -> dict[str, tuple[Array, Array]]:
    """:func:`frozen_arm_capsules` of a selection cycle's input: every other arm at its measured joints, the
    arms holding the object with their fingers at ``object_size`` [m] (the approach and idle planners)."""
    return frozen_arm_capsules(
        arms,
        {r.robot_id: r.q for r in inp.robots},
        planned_id=planned_id,
        holder_ids={r.robot_id for r in inp.robots if r.holding},
        object_size=object_size,
    )
