"""The operator target's reach check, on the core alone: a free grasp of a non-faulted arm, holders first."""

from __future__ import annotations

import numpy as np
import pytest

from config.loader import load_cell
from robots.collision.obstacle import InvalidPoseError
from robots.geometry.se3 import pose_inverse, pose_matrix
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import grasp_faces, object_grasps
from robots.kinematics.object_reach import object_reachable


@pytest.fixture(scope="module")
def rig() -> dict[str, object]:
    cell = load_cell("inspection")
    arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
    return {
        "cell": cell,
        "arms": arms,
        "T_tool_object": pose_inverse(np.asarray(object_grasps(cell.object), dtype=np.float64)),
        "faces": grasp_faces(cell.object),
        "q_ref": {r.id: np.asarray(r.home_q, dtype=np.float64) for r in cell.robots},
    }


def _reach(rig: dict[str, object], T: np.ndarray, **kw: object) -> bool:
    args = {"holders": {}, "committed": {}, "faulted": set(), **kw}
    return object_reachable(
        T,
        rig["arms"],
        rig["T_tool_object"],
        rig["faces"],
        q_ref=rig["q_ref"],
        **args,  # type: ignore[arg-type]
    )


def test_the_initial_pose_is_reachable_and_a_far_one_is_not(rig: dict[str, object]) -> None:
    o = rig["cell"].object.initial_pose  # type: ignore[attr-defined]
    T = pose_matrix(o.position, o.orientation)
    assert _reach(rig, T)
    assert not _reach(rig, pose_matrix((5.0, 0.0, 0.3), (1.0, 0.0, 0.0, 0.0)))
    assert not _reach(rig, T, faulted=set(rig["arms"]))  # type: ignore[call-overload]


def test_a_non_rigid_pose_is_refused(rig: dict[str, object]) -> None:
    T = np.eye(4)
    T[0, 0] = 2.0
    with pytest.raises(InvalidPoseError):
        _reach(rig, T)
