"""The chain search on hand-made windows: the handover's phases must fit where both arms can do their part."""

from __future__ import annotations

import numpy as np

from config.loader import load_cell
from robots.feasibility.branch_tracks import BranchTrack
from robots.feasibility.chain_search import chain_search, handover_samples
from robots.feasibility.handover_timing import HandoverTiming
from robots.kinematics.arm_model import ArmModel

CELL = load_cell("pipe")
ARMS = {r.id: ArmModel(r, CELL.gripper) for r in CELL.robots}
HOME = {r.id: np.array(r.home_q) for r in CELL.robots}  # the two arms 1.1 m apart: always clear of each other
N = 300


def _track(rid: str, grasp: int, start: int, stop: int, grasp_from: int, grasp_to: int) -> BranchTrack:
    m = stop - start + 1
    ok = np.zeros(m, dtype=bool)
    ok[grasp_from - start : grasp_to - start + 1] = True
    return BranchTrack(rid, grasp, start, stop, np.tile(HOME[rid], (m, 1)), ok, "" if stop == N - 1 else "x")


def _search(tracks: list[BranchTrack], phases: tuple[int, int, int, int] = (10, 2, 10, 10)):
    return chain_search(
        tracks,
        ARMS,
        face_of_grasp=tuple(range(6)) * 2,
        n_samples=N,
        phases=phases,
        initial_holder="R1",
        initial_grasp=None,
        object_size=CELL.object.size,
        safety_distance=0.02,
        handover_safety_distance=0.005,
    )


def test_a_handover_that_fits_in_the_overlap_carries_the_chain_on():
    A = _track("R1", 3, 0, 120, 0, 120)
    B = _track("R2", 2, 90, N - 1, 90, N - 1)
    r = _search([A, B])
    assert r.complete
    assert r.reach == N - 1
    assert [link.track for link in r.links] == [0, 1]
    assert r.links[1].handover_start == 90  # as early as B can grasp
    assert r.links[1].entry == 90 + 22  # the next handover may start after release + retreat


def test_too_short_an_overlap_or_no_release_window_stops_at_the_holders_window():
    A = _track("R1", 3, 0, 120, 0, 120)
    assert _search([A, _track("R2", 2, 100, N - 1, 100, N - 1)]).reach == 120  # 21 samples < 22
    A_no_release = _track("R1", 3, 0, 120, 0, 95)  # cannot release after 95: s_r ≥ 90 + 12
    assert _search([A_no_release, _track("R2", 2, 90, N - 1, 90, N - 1)]).reach == 120
    # the same face cannot be shared, and the same arm cannot hand over to itself
    assert _search([A, _track("R2", 3, 90, N - 1, 90, N - 1)]).reach == 120
    assert _search([A, _track("R1", 2, 90, N - 1, 90, N - 1)]).reach == 120


def test_a_chain_of_three_handovers_and_the_phase_arithmetic():
    tracks = [
        _track("R1", 3, 0, 100, 0, 100),
        _track("R2", 2, 70, 180, 70, 180),
        _track("R1", 1, 150, 250, 150, 250),
        _track("R2", 0, 220, N - 1, 220, N - 1),
    ]
    r = _search(tracks)
    assert r.complete
    assert len(r.links) == 4
    timing = HandoverTiming(0.8, 0.25, 0.144, 0.2, 0.8)
    assert handover_samples(timing, rate=0.25, step=np.radians(0.5)) == (31, 5, 29, 29)
    decoupled = HandoverTiming(0.8, 0.25, 0.144, 0.2, 0.8, retreat_coupled=False)
    assert handover_samples(decoupled, rate=0.25, step=np.radians(0.5)) == (31, 5, 6, 29)


def test_an_arm_handed_the_object_back_must_first_travel_from_where_it_left_it():
    """A → B → A: with travel times, A's second grasp starts no earlier than its retreat's end plus the time to
    get from where it let go to its next grasp."""
    A1 = _track("R1", 3, 0, 120, 0, 120)
    B = _track("R2", 2, 90, 200, 90, 200)
    far = HOME["R1"] + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0])  # J6 2 rad away from where A let go
    A2 = BranchTrack("R1", 4, 100, N - 1, np.tile(far, (N - 100, 1)), np.ones(N - 100, dtype=bool), "")
    phases = (10, 2, 10, 10)
    kw = dict(
        face_of_grasp=tuple(range(6)) * 2, n_samples=N, phases=phases, object_size=CELL.object.size,
        safety_distance=0.02, handover_safety_distance=0.005, initial_entries={0: 0},
    )  # fmt: skip
    untimed = chain_search([A1, B, A2], ARMS, **kw)
    assert untimed.complete
    assert untimed.links[2].handover_start == 90 + 22  # B's entry: A is back as soon as it has retreated

    def travel(robot_id, q_from, q_to):  # 1 rad/s on every joint
        return np.max(np.abs(np.asarray(q_to) - q_from[None]), axis=1)

    timed = chain_search([A1, B, A2], ARMS, **kw, travel_s=travel, sample_s=0.05)
    assert timed.complete
    # A left at sample 90 + 22 (its retreat's end), 2 rad at 1 rad/s = 40 samples of 0.05 s
    assert timed.links[2].handover_start == 90 + 22 + 40


def test_no_handover_to_a_track_before_its_earliest_start():
    A = _track("R1", 3, 0, 150, 0, 150)
    B = _track("R2", 2, 90, N - 1, 90, N - 1)
    kw = dict(
        face_of_grasp=tuple(range(6)) * 2, n_samples=N, phases=(10, 2, 10, 10), object_size=CELL.object.size,
        safety_distance=0.02, handover_safety_distance=0.005, initial_entries={0: 0},
    )  # fmt: skip
    assert chain_search([A, B], ARMS, **kw, earliest_start={1: 100}).links[1].handover_start == 100
    assert chain_search([A, B], ARMS, **kw, earliest_start={1: 130}).reach == 150  # too late: 130 + 22 > 150
