"""The joint path planner in the pipe cell: R2 reaches over the pipe without touching it or R1, the path's
ticks pass the command guard, an invalid goal is refused at once, and the time parameterisation keeps every
step within the speed limits."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from config.loader import load_cell
from config.schema import CellConfig
from robots.collision.collision_scene import CollisionScene
from robots.collision.segment_distance import capsule_distances
from robots.errors import InvalidInputError
from robots.geometry.se3 import translation
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import T_tool_object, object_grasps, pregrasp_pose
from robots.planning.frozen_arms import frozen_arm_capsules
from robots.planning.joint_path import JointPath, path_length_rad
from robots.planning.joint_path_planner import JointPathPlanner, time_parameterize
from robots.safety.command_guard import CommandGuard
from tests.robots.planning.two_arm_cell import object_pose, two_arm_cell

T_C = 0.018  # [s]
FINE_RAD = 0.005  # independent check resolution, 6× finer than the planner's [rad]
GRASP_R1 = 3  # −y face: R1 (at y = −0.55) holds it from its side
GRASP_R2 = 2  # +y face: R2 comes from the other side, over the pipe
T_OBJECT = translation(0.0, 0.0, 0.7)  # 0.2 m above the pipe's axis


class PipeCell:
    """The pipe cell with R1 holding the cube above the pipe and R2 at home, to take it over."""

    def __init__(self) -> None:
        self.cell: CellConfig = load_cell("pipe")
        self.arms = {r.id: ArmModel(r, self.cell.gripper) for r in self.cell.robots}
        self.scene = CollisionScene(self.cell)
        self.safety = self.cell.method.collision.safety_distance
        self.size = self.cell.object.size
        grasps = object_grasps(self.cell.object)
        r1, r2 = self.arms["R1"], self.arms["R2"]
        self.home_r2 = np.array(self.cell.robots[1].home_q)
        sol1 = r1.ik(T_OBJECT, T_tool_object(grasps[GRASP_R1]), np.array(self.cell.robots[0].home_q))
        assert sol1.reachable[0]
        self.q_r1 = sol1.q[0]
        T_pre = pregrasp_pose(T_OBJECT, grasps[GRASP_R2], self.cell.object.pregrasp_standoff)
        T_to = T_tool_object(grasps[GRASP_R2])
        sol2 = r2.ik(T_pre @ T_to, T_to, self.home_r2)
        assert sol2.reachable[0]
        self.q_pregrasp = sol2.q[0]
        self.others = frozen_arm_capsules(
            self.arms,
            {"R1": self.q_r1, "R2": self.home_r2},
            planned_id="R2",
            holder_ids={"R1"},
            object_size=self.size,
        )

    def planner(self, **options: float) -> JointPathPlanner:
        # generous budget: a loaded CI machine must not turn a planning test into a timeout test
        opts: dict[str, float] = {"max_time_s": 3.0, **options}
        return JointPathPlanner(self.arms["R2"], self.scene, safety_distance=self.safety, **opts)  # type: ignore[arg-type]

    def distances(self, Q: np.ndarray) -> np.ndarray:
        """(n, c−1) R2's moving capsules' distances [m] to the pipe, floor and R1 (measured here, not by the
        planner's checker)."""
        r2 = self.arms["R2"]
        d = self.scene.link_distances(
            r2.capsule_segments(Q), r2.capsule_radii, others=self.others, include_line_of_sight=False
        ).distance
        moving = [i for i, c in enumerate(r2.capsules) if c.name != "base_link"]
        return np.asarray(d)[:, moving]


@pytest.fixture(scope="module")
def pipe() -> PipeCell:
    return PipeCell()


def _densify(W: np.ndarray, step_rad: float) -> np.ndarray:
    """(k, 6) points along the waypoints' straight segments, max joint step ≤ step_rad [rad]."""
    pts = [W[:1]]
    for a, b in itertools.pairwise(W):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step_rad)))
        pts.append(a + np.arange(1, n + 1)[:, None] / n * (b - a))
    return np.concatenate(pts)


def _stream_through_guard(pipe: PipeCell, q_start: np.ndarray, commands: np.ndarray) -> None:
    """Every command, tick after tick from ``q_start``, is accepted by the command guard (R1 holding)."""
    guard = CommandGuard.for_cell(pipe.cell, pipe.arms, pipe.scene, comm_period_s=T_C)
    q_last = q_start
    v_last = np.zeros(6)  # from rest, within the acceleration limits (and their braking paths) too
    for k, q in enumerate(commands):
        v = guard.check(
            "R2",
            q_last,
            q,
            q_others={"R1": pipe.q_r1},
            T_world_object=T_OBJECT,
            holder_ids={"R1"},
            v_last=v_last,
            log=False,
        )
        assert v.accepted, f"tick {k}/{len(commands)}: {v.reason}"
        v_last = (q - q_last) / T_C
        q_last = q


def _straight_is_blocked(pipe: PipeCell, q_a: np.ndarray, q_b: np.ndarray) -> bool:
    return bool(np.any(pipe.distances(_densify(np.stack([q_a, q_b]), FINE_RAD)) < pipe.safety))


# ----------------------------------------------------------------------------------------------------------


def test_reaches_over_the_pipe_where_the_straight_line_hits_it(pipe: PipeCell) -> None:
    assert _straight_is_blocked(pipe, pipe.home_r2, pipe.q_pregrasp), "the test needs a blocked straight line"
    path = pipe.planner().plan(pipe.home_r2, pipe.q_pregrasp, others=pipe.others, jaw_width=None)
    assert path is not None
    assert path.waypoints.shape[0] > 2
    np.testing.assert_array_equal(path.waypoints[0], pipe.home_r2)
    np.testing.assert_array_equal(path.waypoints[-1], pipe.q_pregrasp)
    assert path.length_rad == pytest.approx(path_length_rad(path.waypoints))
    arm = pipe.arms["R2"]
    dense = _densify(path.waypoints, FINE_RAD)
    assert np.all(arm.within_limits(dense))
    d = pipe.distances(dense)
    assert d.min() >= pipe.safety, f"a point of the path is {d.min():.4f} m from an obstacle"


def test_every_tick_of_the_planned_path_passes_the_guard(pipe: PipeCell) -> None:
    """What the handover will do: stream the time-parameterised path through the guard."""
    path = pipe.planner().plan(pipe.home_r2, pipe.q_pregrasp, others=pipe.others)
    assert path is not None
    arm = pipe.arms["R2"]
    commands = time_parameterize(path, arm.v_max, T_C, arm.a_max)
    _stream_through_guard(pipe, pipe.home_r2, commands)
    np.testing.assert_array_equal(commands[-1], pipe.q_pregrasp)


def test_a_straight_line_that_is_valid_gives_two_waypoints(pipe: PipeCell) -> None:
    q_goal = pipe.home_r2 + np.array([0.4, -0.2, 0.1, 0.3, 0.0, -0.5])
    assert not _straight_is_blocked(pipe, pipe.home_r2, q_goal)
    path = pipe.planner().plan(pipe.home_r2, q_goal, others=pipe.others)
    assert path is not None
    assert path.is_straight
    np.testing.assert_array_equal(path.waypoints, np.stack([pipe.home_r2, q_goal]))


def test_a_goal_inside_a_margin_gives_none_at_once(pipe: PipeCell) -> None:
    # R2 grasping a cube that lies on the pipe: its open lower finger (4.5 cm below the cube's centre) is in it
    T_to = T_tool_object(object_grasps(pipe.cell.object)[GRASP_R2])
    q_bad = pipe.arms["R2"].ik(translation(0.0, 0.0, 0.58), T_to, pipe.q_pregrasp).q[0]
    assert np.all(np.isfinite(q_bad))
    assert pipe.distances(q_bad[None]).min() < pipe.safety
    planner = pipe.planner()
    t0 = time.perf_counter()
    assert planner.plan(pipe.home_r2, q_bad, others=pipe.others) is None
    assert time.perf_counter() - t0 < 0.5  # one check, no search (the budget is 3 s)


def test_a_goal_outside_the_joint_limits_gives_none(pipe: PipeCell) -> None:
    q_goal = pipe.home_r2.copy()
    q_goal[0] = pipe.arms["R2"].q_upper[0] + 0.1
    assert pipe.planner().plan(pipe.home_r2, q_goal) is None


def test_bad_input_raises(pipe: PipeCell) -> None:
    planner = pipe.planner()
    with pytest.raises(InvalidInputError):
        planner.plan(np.zeros(5), pipe.q_pregrasp)
    with pytest.raises(InvalidInputError):
        planner.plan(pipe.home_r2, np.full(6, np.nan))
    q_out = pipe.home_r2.copy()
    q_out[1] = pipe.arms["R2"].q_lower[1] - 0.2
    with pytest.raises(InvalidInputError, match="outside the joint limits"):
        planner.plan(q_out, pipe.q_pregrasp)
    with pytest.raises(InvalidInputError):
        JointPathPlanner(pipe.arms["R2"], pipe.scene, safety_distance=-0.01)


def test_the_same_seed_gives_the_same_path(pipe: PipeCell) -> None:
    a = pipe.planner(seed=7).plan(pipe.home_r2, pipe.q_pregrasp, others=pipe.others)
    b = pipe.planner(seed=7).plan(pipe.home_r2, pipe.q_pregrasp, others=pipe.others)
    assert a is not None
    assert b is not None
    np.testing.assert_array_equal(a.waypoints, b.waypoints)


def test_no_path_within_the_budget_gives_none(pipe: PipeCell) -> None:
    planner = pipe.planner(max_time_s=1e-4)
    assert planner.plan(pipe.home_r2, pipe.q_pregrasp, others=pipe.others) is None


def test_a_start_inside_a_margin_may_be_left_but_not_approached(pipe: PipeCell) -> None:
    """An arm pushed inside a margin: the path leaves it without getting closer (the guard's rule)."""
    # a start a few mm inside the margin: step from home toward the pipe until a capsule is inside
    line = _densify(np.stack([pipe.home_r2, pipe.q_pregrasp]), FINE_RAD)
    d_line = pipe.distances(line).min(axis=1)
    k = int(np.flatnonzero(d_line < pipe.safety)[0])
    q_in = line[k]
    assert 0.0 < d_line[k] < pipe.safety
    assert pipe.planner().plan(q_in, pipe.q_pregrasp, others=pipe.others, start_may_violate=False) is None
    path = pipe.planner().plan(q_in, pipe.q_pregrasp, others=pipe.others)
    assert path is not None
    D = pipe.distances(_densify(path.waypoints, FINE_RAD))
    inside = D[1:] < pipe.safety
    closer = D[1:] < D[:-1] - 1e-6
    assert not np.any(inside & closer), "the path brings a capsule inside its margin closer"
    assert D[-1].min() >= pipe.safety
    _stream_through_guard(pipe, q_in, time_parameterize(path, pipe.arms["R2"].v_max, T_C, pipe.arms["R2"].a_max))


# ----------------------------------------------------------------------------------------------------------
# time parameterisation


@settings(max_examples=60, deadline=None)
@given(
    W=hnp.arrays(np.float64, st.tuples(st.integers(2, 6), st.just(6)), elements=st.floats(-3.0, 3.0)),
    v_max=hnp.arrays(np.float64, (6,), elements=st.floats(0.5, 12.0)),
    dt=st.floats(0.004, 0.05),
)
def test_time_parameterisation_steps_within_the_speed_limits_and_ends_on_the_goal(
    W: np.ndarray, v_max: np.ndarray, dt: float
) -> None:
    path = JointPath(waypoints=W, length_rad=path_length_rad(W), planning_time_s=0.0)
    Q = time_parameterize(path, v_max, dt)
    assert Q.ndim == 2
    assert Q.shape[1] == 6
    steps = np.abs(np.diff(np.vstack([W[:1], Q]), axis=0))
    assert np.all(steps <= v_max * dt + 1e-9)
    np.testing.assert_array_equal(Q[-1], W[-1])
    # synchronised: every command lies on the waypoints' straight segments (each waypoint is commanded)
    for w in W[1:]:
        if np.any(w != W[0]):
            assert np.min(np.abs(Q - w).max(axis=1)) < 1e-12
    # no slower than needed: one segment takes ⌈max_j |Δ_j| / (v_max_j·dt)⌉ periods
    expected = sum(int(np.ceil(np.max(np.abs(b - a) / (v_max * dt)))) for a, b in itertools.pairwise(W))
    assert Q.shape[0] == max(expected, 1)


def test_time_parameterisation_of_a_zero_length_path_commands_the_goal_once() -> None:
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    Q = time_parameterize(JointPath(np.stack([q, q]), 0.0, 0.0), np.ones(6), T_C)
    np.testing.assert_array_equal(Q, q[None])


def test_time_parameterisation_refuses_bad_speeds() -> None:
    W = np.zeros((2, 6))
    with pytest.raises(InvalidInputError):
        time_parameterize(JointPath(W, 0.0, 0.0), np.zeros(6), T_C)
    with pytest.raises(InvalidInputError):
        time_parameterize(JointPath(W, 0.0, 0.0), np.ones(6), 0.0)


def test_the_checker_measures_the_line_of_sight_without_the_excluded_fingers() -> None:
    """A cell with a camera: the checker's distances are the scene's, with base_link dropped and the fingers
    (by their indices in ArmModel.capsules) kept off the line of sight."""
    cell = two_arm_cell(camera=True, obstacle=True)
    arm = ArmModel(cell.robots[0], cell.gripper)
    scene = CollisionScene(cell)
    names = [c.name for c in arm.capsules]
    fingers = [i for i, n in enumerate(names) if n.startswith("gripper_finger")]
    moving = [i for i, n in enumerate(names) if n != "base_link"]
    T_obj = object_pose()
    planner = JointPathPlanner(arm, scene, safety_distance=0.02)
    check = planner.checker(T_world_object=T_obj, exclude_links_from_los=fingers)
    Q = np.random.default_rng(3).uniform(arm.q_lower, arm.q_upper, (40, 6))
    expected = scene.link_distances(
        arm.capsule_segments(Q), arm.capsule_radii, T_world_object=T_obj, exclude_links_from_los=fingers
    ).distance[:, moving]
    np.testing.assert_array_equal(check.distances(Q), expected)
    with_fingers = planner.checker(T_world_object=T_obj).distances(Q)
    assert np.any(with_fingers < expected)  # the line of sight is measured, and the exclusion matters
    with pytest.raises(InvalidInputError):
        planner.checker(exclude_links_from_los=[len(names)])


def test_goes_around_another_arms_capsule_in_the_way(pipe: PipeCell) -> None:
    """A capsule of "another arm" where R2's gripper passes halfway along a valid straight line."""
    arm = pipe.arms["R2"]
    q_goal = pipe.home_r2 + np.array([0.4, -0.2, 0.1, 0.3, 0.0, -0.5])
    p_mid = arm.tool_pose(0.5 * (pipe.home_r2 + q_goal))[:3, 3]
    half = np.array([0.0, 0.0, 0.05])  # a vertical capsule 0.1 m long, 4 cm radius, around the tool's path
    blocker = {"R9": (np.array([[p_mid - half, p_mid + half]]), np.array([0.04]))}
    planner = pipe.planner()
    assert planner.plan(pipe.home_r2, q_goal, others=pipe.others).is_straight  # type: ignore[union-attr]
    path = planner.plan(pipe.home_r2, q_goal, others={**pipe.others, **blocker})
    assert path is not None
    assert not path.is_straight
    dense = _densify(path.waypoints, FINE_RAD)
    d = pipe.scene.link_distances(
        arm.capsule_segments(dense),
        arm.capsule_radii,
        others={**pipe.others, **blocker},
        include_line_of_sight=False,
    ).distance[:, 1:]  # capsule 0 is base_link
    assert d.min() >= pipe.safety


def test_shortcuts_shorten_the_search_path(pipe: PipeCell) -> None:
    raw = pipe.planner(shortcut_attempts=0).plan(pipe.home_r2, pipe.q_pregrasp, others=pipe.others)
    smooth = pipe.planner().plan(pipe.home_r2, pipe.q_pregrasp, others=pipe.others)
    assert raw is not None
    assert smooth is not None
    assert smooth.length_rad < raw.length_rad
    np.testing.assert_array_equal(smooth.waypoints[-1], pipe.q_pregrasp)


def test_frozen_arms_are_the_other_arms_capsules_with_a_holders_fingers_closed(pipe: PipeCell) -> None:
    r1 = pipe.arms["R1"]
    assert set(pipe.others) == {"R1"}  # the planned arm is left out
    segments, radii = pipe.others["R1"]
    np.testing.assert_array_equal(segments, r1.capsule_segments(pipe.q_r1[None], jaw_width=pipe.size)[0])
    np.testing.assert_array_equal(radii, r1.capsule_radii)
    open_jaws = frozen_arm_capsules(pipe.arms, {"R1": pipe.q_r1}, planned_id="R2")["R1"][0]
    assert not np.array_equal(open_jaws, segments)
    with pytest.raises(InvalidInputError):
        frozen_arm_capsules(pipe.arms, {"R1": np.full(6, np.nan)}, planned_id="R2")


def test_a_start_inside_another_arms_margin_moves_no_capsule_pair_closer(pipe: PipeCell) -> None:
    """The escape rule as the guard applies it to other arms: per capsule pair."""
    arm = pipe.arms["R2"]
    q_goal = pipe.home_r2 + np.array([0.4, -0.2, 0.1, 0.3, 0.0, -0.5])
    p_mid = arm.tool_pose(0.5 * (pipe.home_r2 + q_goal))[:3, 3]
    half = np.array([0.0, 0.0, 0.05])
    blocker_seg, blocker_rad = np.array([[p_mid - half, p_mid + half]]), np.array([0.04])
    others = {**pipe.others, "R9": (blocker_seg, blocker_rad)}

    def pair_distances(Q: np.ndarray) -> np.ndarray:
        S = arm.capsule_segments(Q)[:, 1:]  # moving capsules
        r = arm.capsule_radii[1:]
        return capsule_distances(S, r[None], blocker_seg[:, None], blocker_rad[:, None]).distance  # (n, c)

    line = _densify(np.stack([pipe.home_r2, q_goal]), FINE_RAD)
    d_line = pair_distances(line).min(axis=1)
    k = int(np.flatnonzero(d_line < pipe.safety)[0]) + 2  # a few mm inside the blocker's margin
    q_in = line[k]
    assert 0.0 < d_line[k] < pipe.safety
    path = pipe.planner().plan(q_in, pipe.q_pregrasp, others=others)
    assert path is not None
    P = pair_distances(_densify(path.waypoints, FINE_RAD))
    assert not np.any((P[1:] < pipe.safety) & (P[1:] < P[:-1] - 1e-6))
    assert P[-1].min() >= pipe.safety


def test_a_plan_is_joined_from_the_arms_last_command_or_refused_when_it_starts_too_far() -> None:
    from robots.planning.path_timing import PLAN_START_TOLERANCE_RAD, commands_joining_plan

    v_max = np.full(6, 2.0)
    W = np.array([np.zeros(6), np.full(6, 0.5)])
    q_last = np.full(6, -0.3)  # the arm went on past where the plan was measured from
    commands = commands_joining_plan(q_last, W, v_max, T_C)
    assert commands is not None
    steps = np.abs(np.diff(np.vstack([q_last, commands]), axis=0))
    assert np.all(steps <= v_max * T_C + 1e-12)
    np.testing.assert_array_equal(commands[-1], W[-1])
    assert np.any(np.all(np.abs(commands - W[0]) <= 1e-12, axis=1)), "the join goes through the plan's start"
    far = np.full(6, -(PLAN_START_TOLERANCE_RAD + 0.01))
    assert commands_joining_plan(far, W, v_max, T_C) is None
