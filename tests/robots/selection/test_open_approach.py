"""A free robot's grasp is only available when it can get there with its jaws open (selection.candidate_indices).

Inspection cell with the paper's six grasps, the cube turned 60° about z and held by R2 on face +y: R1's best
grasp by the indices is face −x, but with its jaws open (on the way in, before closing) a finger enters the
camera's line of sight next to the cube, where the guard refuses the approach. Eq. (9): it cannot take over
(t_transf = ∞). The shipped cell also offers each face with the jaws turned 90° (``object.jaw_angles_deg``):
there R1 takes over on −x at 90°, its open fingers above and below the cube, off the line of sight.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from config.loader import load_cell
from config.schema import CellConfig
from robots.kinematics.cube_grasps import pregrasp_pose
from robots.selection import candidate_indices
from robots.selection.selection_result import OperatorTrajectory

sys.path.insert(0, str(Path(__file__).parent))
from evaluator_helpers import holder_input, make_evaluator


def _six_grasps() -> CellConfig:
    cell = load_cell("inspection")
    cell.object.jaw_angles_deg = (0.0,)
    return cell


def _turned_cube(yaw_deg: float) -> OperatorTrajectory:
    cell = load_cell("inspection")
    p0 = np.array(cell.object.initial_pose.position)
    h = math.radians(yaw_deg) / 2.0
    q = np.array([math.cos(h), 0.0, 0.0, math.sin(h)])
    return OperatorTrajectory(np.arange(6) * 0.144, np.tile(p0, (6, 1)), np.tile(q, (6, 1)))


def test_a_grasp_whose_open_fingers_enter_the_line_of_sight_cannot_be_taken_over() -> None:
    ev = make_evaluator(_six_grasps())
    inp = holder_input(ev, _turned_cube(60.0), holder="R2", grasp=2)
    r1 = ev.evaluate(inp).robots["R1"]
    assert r1.grasp == 1
    assert not r1.available
    assert r1.reason == "cannot take over in time"
    assert math.isinf(r1.t_transf_s)
    # independently: R1's grasp and pre-grasp on face −x, jaws open, come within the margin of the line of sight
    cell, arm, scene = ev.cell, ev.arms["R1"], ev.scene
    T_obj = inp.T_world_object
    moving = [i for i, c in enumerate(arm.capsules) if c.name != "base_link"]
    r1_q = next(r.q for r in inp.robots if r.robot_id == "R1")
    T_pre = pregrasp_pose(T_obj, ev.T_object_tool[1], cell.object.pregrasp_standoff) @ ev.T_tool_object[1]
    d = []
    for T in (T_obj, T_pre):
        s = arm.ik(T[None], ev.T_tool_object[1], r1_q)
        assert s.reachable[0]
        seg = arm.capsule_segments(s.q, jaw_width=None)[:, moving]
        d.append(float(scene.link_distances(seg, arm.capsule_radii[moving], T_world_object=T_obj).distance.min()))
    assert min(d) < cell.method.collision.safety_distance


def test_without_the_open_jaw_check_that_grasp_would_have_been_offered(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same cycle with the check switched off: R1 would be available on face −x (and its approach stall)."""
    ev = make_evaluator(_six_grasps())
    monkeypatch.setattr(
        candidate_indices, "open_approach_clear", lambda d_open, margin: np.ones(d_open.shape[0] // 2, dtype=bool)
    )
    r1 = ev.evaluate(holder_input(ev, _turned_cube(60.0), holder="R2", grasp=2)).robots["R1"]
    assert r1.grasp == 1
    assert r1.available


def test_with_the_jaws_turned_90_degrees_the_same_face_can_be_taken_over() -> None:
    ev = make_evaluator("inspection")  # faces at 0° and 90°: grasp 6 + 1 is −x at 90°
    r1 = ev.evaluate(holder_input(ev, _turned_cube(60.0), holder="R2", grasp=2)).robots["R1"]
    assert r1.grasp == 7
    assert r1.available, r1.reason
    assert math.isfinite(r1.t_transf_s)
