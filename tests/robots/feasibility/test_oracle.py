"""The feasibility oracle against the guard and the IK it claims to agree with, and its limits for the cells."""

from __future__ import annotations

import math

import numpy as np
import pytest

from config.loader import load_cell
from config.schema import CellConfig
from robots.collision.collision_scene import CollisionScene
from robots.feasibility import HandoverTiming, named_task, report_at, sample_task
from robots.feasibility.arm_windows import BRANCH_STEP_RAD, Blocked
from robots.feasibility.branch_tracks import branch_tracks
from robots.kinematics.cube_grasps import object_grasps
from robots.safety.command_guard import CommandGuard


def _cell(jaw_angles: tuple[float, ...]) -> CellConfig:
    cell = load_cell("inspection")
    cell.object.jaw_angles_deg = jaw_angles
    return cell


@pytest.fixture(scope="module")
def half_turn() -> object:
    """Inspection, six grasps, −z turn of 180° sampled every 1°."""
    cell = _cell((0.0,))
    return sample_task(cell, named_task(cell, "turn-z", length=math.pi), step=math.radians(1.0))


def test_every_hold_sample_puts_the_object_on_the_task_within_the_joint_limits(half_turn) -> None:
    g = half_turn
    T_task = g.task.poses(g.progress)
    G = object_grasps(g.cell.object)
    for s in g.samples:
        arm = g.arms[s.robot_id]
        i, b = np.nonzero(s.hold == Blocked.OK)
        if not i.size:
            continue
        q = s.q[i, b]
        assert np.all(q >= arm.q_lower)
        assert np.all(q <= arm.q_upper)
        T = arm.object_poses(q, np.linalg.inv(G[s.grasp]))
        np.testing.assert_allclose(T, T_task[i], atol=1e-9)


def test_where_the_oracle_says_an_arm_can_grasp_the_guard_lets_it_open_its_jaws_and_where_not_it_does_not(
    half_turn,
) -> None:
    g = half_turn
    guard = CommandGuard.for_cell(g.cell, g.arms, CollisionScene(g.cell))
    T_task = g.task.poses(g.progress)
    rng = np.random.default_rng(0)
    checked = {"ok": 0, "open": 0}
    for s in g.samples:
        for code, key in ((Blocked.OK, "ok"), (Blocked.OPEN_JAWS, "open")):
            i, b = np.nonzero(s.grasp_release == code)
            for k in rng.permutation(i.size)[:4]:
                verdict = guard.open_jaws_clear(s.robot_id, s.q[i[k], b[k]], T_world_object=T_task[i[k]])
                assert (verdict is None) == (code == Blocked.OK), (s.robot_id, s.grasp, i[k], verdict)
                checked[key] += 1
    assert checked["ok"] > 10
    assert checked["open"] > 5


def test_a_hold_window_never_flips_a_branch_nor_outruns_the_joint_speeds(half_turn) -> None:
    g = half_turn
    rate = 0.25
    dt = g.step / rate
    for s in g.samples:
        arm = g.arms[s.robot_id]
        for tr in branch_tracks(s, dt_s=dt, v_max=np.asarray(arm.v_max)):
            dq = np.abs(np.diff(tr.q, axis=0))
            assert np.all(dq <= np.minimum(np.asarray(arm.v_max) * dt, BRANCH_STEP_RAD) + 1e-12)
            assert tr.stop == g.progress.size - 1 or tr.end_reason  # every window that ends says why


def test_with_one_arm_the_chain_is_its_first_window_and_the_pair_gets_further() -> None:
    cell = _cell((0.0, 90.0))
    task = named_task(cell, "turn-z", length=math.radians(360.0))
    pair = report_at(sample_task(cell, task), 0.25)
    single = cell.model_copy(deep=True)
    single.robots = [r for r in single.robots if r.id == "R1"]
    alone = report_at(sample_task(single, task), 0.25)
    assert len(alone.chain.links) == 1
    assert math.degrees(alone.limit) < 130.0  # R1 alone: its −y window, then the line of sight or a limit
    assert pair.chain.complete
    assert len(pair.chain.links) >= 4
    assert alone.limit < pair.limit


def test_six_fixed_grasps_stop_a_z_turn_that_the_90_degree_jaw_grasps_complete() -> None:
    """Issue 11's finding, item 1's decision: with the six grasps a −z turn cannot pass ~120° at any rate;
    offering every face also with the jaws at 90° makes 720° feasible at the demo's 0.25 rad/s."""
    reports = {}
    for angles in ((0.0,), (0.0, 90.0)):
        cell = _cell(angles)
        reports[angles] = report_at(sample_task(cell, named_task(cell, "turn-z")), 0.25)
    six, twelve = reports[(0.0,)], reports[(0.0, 90.0)]
    assert 100.0 < math.degrees(six.limit) < 125.0
    assert not six.chain.complete
    slow = report_at(six.geometry, 0.02)
    assert not slow.chain.complete
    assert math.degrees(slow.limit) < 125.0
    assert twelve.chain.complete
    assert math.degrees(twelve.limit) == pytest.approx(720.0)


def test_a_longer_handover_shortens_the_chain() -> None:
    cell = _cell((0.0, 90.0))
    g = sample_task(cell, named_task(cell, "turn-z"))
    base = HandoverTiming.from_cell(cell)
    # three times the legs of the handover before issue 11 (0.08 m at 0.1 m/s each way, both holding for T_s)
    slow = HandoverTiming(2.4, base.grasp_s, 0.144, base.release_s, 2.4)
    assert report_at(g, 0.25, base).chain.complete
    assert report_at(g, 0.25, slow).limit < report_at(g, 0.25, base).limit


def test_from_where_the_service_starts_the_chain_begins_on_its_grasp_and_branch() -> None:
    """The task table compares the service with the oracle started where the service starts: its initial
    holder on the grasp and IK branch the controller picks (nearest home), not the best of all of them."""
    from robots.planning.cell_controller import CellController
    from robots.planning.initial_hold import initial_hold

    cell = load_cell("pipe")
    geometry = sample_task(cell, named_task(cell, "orbit-turning", length=math.radians(120.0)))
    start = initial_hold(cell, geometry.arms)
    assert start is not None
    controller = CellController(cell, geometry.arms, None)
    assert controller.grasp[start.robot_id] == start.grasp
    np.testing.assert_allclose(controller.initial_q[start.robot_id], start.q)
    free = report_at(geometry, 0.3)
    fixed = report_at(geometry, 0.3, start=start)
    first = fixed.tracks[fixed.chain.links[0].track]
    assert (first.robot_id, first.grasp) == (start.robot_id, start.grasp)
    assert np.max(np.abs(first.q[0] - start.q)) <= BRANCH_STEP_RAD
    assert fixed.limit <= free.limit
