"""Can some arm hold the object at a pose? The operator target's reach check (every pose, every twist step)."""

from __future__ import annotations

from collections.abc import Container, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from robots.collision.obstacle import validated_pose
from robots.kinematics.arm_model import ArmModel

Array = npt.NDArray[np.float64]


def object_reachable(
    T_world_object: Array,
    arms: Mapping[str, ArmModel],
    T_tool_object: Array,
    faces: Sequence[int],
    *,
    q_ref: Mapping[str, Array],
    holders: Mapping[str, int | None],
    committed: Mapping[str, int],
    faulted: Container[str],
) -> bool:
    """Some non-faulted arm reaches ``T_world_object`` (4, 4) with a free grasp (one batched IK per arm).

    Args:
        arms: robot id → arm model.
        T_tool_object: (n, 4, 4) the object in the tool frame for each grasp.
        faces: (n,) the cube face of each grasp (``robots.kinematics.cube_grasps.grasp_faces``).
        q_ref: robot id → (6,) the joints the IK stays nearest [rad] (measured, else home).
        holders: robot id → grasp of the arms holding the object (their own grasp is the one checked).
        committed: robot id → grasp of every arm on the object or approaching/leaving it: every jaw angle of
            those faces is busy for the others.
        faulted: arms never considered.

    ``T_world_object`` is validated once here (rigid, finite: ``InvalidPoseError`` otherwise); the IK then runs
    unvalidated. The holders are tried first: their own grasp usually answers.
    """
    validated_pose(T_world_object, what="T_world_object")
    busy_faces = {faces[g] for g in committed.values()}
    for rid in sorted(arms, key=lambda rid: holders.get(rid) is None):
        if rid in faulted:
            continue
        own = holders.get(rid)
        grasps = [own] if own is not None else [g for g, f in enumerate(faces) if f not in busy_faces]
        if not grasps:
            continue
        T = np.broadcast_to(T_world_object, (len(grasps), 4, 4))
        # unvalidated: T is rigid by construction (checked once above), T_tool_object are the cell's grasps
        sol = arms[rid].ik(T, T_tool_object[grasps], q_ref[rid], validate=False)
        if bool(np.any(sol.reachable)):
            return True
    return False
