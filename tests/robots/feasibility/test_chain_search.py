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
