"""Evaluator (§III–IV) on the shipped cells: what the service and the operator see each selection cycle."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from config.loader import load_cell
from robots.selection.evaluator import Evaluator
from robots.selection.selection_result import EvaluationInput, OperatorTrajectory, RobotInput
from tests.reference.evaluator_reference import evaluate_reference

sys.path.insert(0, str(Path(__file__).parent))
from evaluator_helpers import holder_input, line_trajectory, make_evaluator


def _initial(cell_name: str) -> tuple[np.ndarray, Evaluator]:
    ev = make_evaluator(cell_name)
    return np.array(ev.cell.object.initial_pose.position), ev


@pytest.mark.parametrize("cell_name", ["inspection", "pipe"])
def test_result_has_every_robot_with_indices_in_range_and_the_holder_selected(cell_name: str) -> None:
    p0, ev = _initial(cell_name)
    inp = holder_input(ev, line_trajectory(p0, [0.0, 0.0, 0.0]))
    res = ev.evaluate(inp)
    k = ev.cell.method.prediction.horizon_steps
    assert set(res.robots) == {r.id for r in ev.cell.robots}
    assert res.prediction.positions.shape == (k + 1, 3)
    assert res.prediction.std.shape == (k + 1, 6)
    np.testing.assert_allclose(res.prediction.positions[0], p0)
    holder = ev.cell.object.initial_holder or ev.cell.robots[0].id
    assert res.selected == holder
    assert res.hold_reason is None
    for _rid, e in res.robots.items():
        for v in (e.RJ, e.Phi, e.CR, e.Reval):
            assert 0.0 <= v <= 1.0
        assert e.J_bar.shape == (6,)
        assert e.Reval == pytest.approx(e.RJ * e.Phi * e.CR) or e.reason is not None  # Eq. (11)
        assert np.prod(e.J_bar) == pytest.approx(e.RJ)
    h = res.robots[holder]
    assert h.availability == 1.0
    assert h.t_transf_s == 0.0
    assert h.reason is None
    assert h.available
    assert h.q_grasp is not None
    np.testing.assert_allclose(h.q_grasp, next(r.q for r in inp.robots if r.robot_id == holder), atol=0.0)
    assert h.ellipsoid is not None
    assert h.ellipsoid.radii.shape == (3,)
    assert res.compute_time_s > 0.0


def test_the_active_robot_keeps_its_grasp_and_the_others_take_only_free_grasps() -> None:
    p0, ev = _initial("inspection")
    inp = holder_input(ev, line_trajectory(p0, [0.0, 0.0, 0.0]))
    res = ev.evaluate(inp)
    held = next(r.grasp for r in inp.robots if r.robot_id == "R1")
    assert res.robots["R1"].grasp == held
    best_free = res.robots["R2"].grasp
    assert best_free is not None
    assert best_free != held
    # take R2's favourite grasp away as well: it must pick another free one or none, never a busy one
    for busy in ({held, best_free}, set(range(6)) - {held}):
        inp2 = EvaluationInput(**{**inp.__dict__, "busy_grasps": frozenset(busy), "time_s": inp.time_s})
        e = make_evaluator("inspection").evaluate(inp2).robots["R2"]
        assert e.grasp not in busy - {None}
    assert (
        make_evaluator("inspection")
        .evaluate(EvaluationInput(**{**inp.__dict__, "busy_grasps": frozenset(range(6))}))
        .robots["R2"]
        .reason
        == "no free grasp"
    )


def test_a_faulted_robot_is_never_selected_and_says_why() -> None:
    p0, ev = _initial("inspection")
    inp = holder_input(ev, line_trajectory(p0, [0.0, 0.0, 0.0]), faults={"R1": "link lost"})
    res = ev.evaluate(inp)
    assert res.robots["R1"].reason == "faulted: link lost"
    assert not res.robots["R1"].available
    assert res.selected != "R1"
    both = holder_input(ev, line_trajectory(p0, [0.0, 0.0, 0.0]), faults={"R1": "link lost", "R2": "e-stop"})
    res2 = make_evaluator("inspection").evaluate(both)
    assert res2.selected is None
    assert res2.hold_reason is not None
    assert "R1: faulted: link lost" in res2.hold_reason
    assert "R2: faulted: e-stop" in res2.hold_reason


def test_no_robot_can_continue_holds_the_object_with_a_reason() -> None:
    cell = load_cell("pipe")
    ev = make_evaluator(cell)
    p0 = np.array(cell.object.initial_pose.position)
    # driven into the pipe: the holder is in contact, the other arm cannot take over
    res = ev.evaluate(holder_input(ev, line_trajectory(p0 + np.array([0.0, 0.1, 0.0]), [0.0, 0.1, 0.0])))
    assert res.selected is None
    assert res.hold_reason is not None
    assert res.hold_reason.startswith("no robot can continue safely")
    assert "R1: collision with pipe" in res.hold_reason


def test_av_below_zero_discards_a_robot_and_the_active_one_stays_selected() -> None:
    cell = load_cell("inspection")
    cell.method.collision.t_transf_s = 1000.0  # the paper's constant t_transf, far above any t'_imp
    ev = make_evaluator(cell)
    p0 = np.array(cell.object.initial_pose.position)
    res = ev.evaluate(holder_input(ev, line_trajectory(p0, [0.0, 0.0, 0.0])))
    r2 = res.robots["R2"]
    assert r2.t_transf_s == 1000.0
    assert r2.availability < 0.0
    assert not r2.available
    assert r2.reason == "cannot take over in time"
    assert res.robots["R1"].availability == 1.0
    assert res.selected == "R1"
    # with a short t_transf the same R2 is available (the discard came from Av alone)
    cell.method.collision.t_transf_s = 0.5
    res2 = make_evaluator(cell).evaluate(holder_input(ev, line_trajectory(p0, [0.0, 0.0, 0.0])))
    assert res2.robots["R2"].availability > 0.0
    assert res2.robots["R2"].available


def test_cr_falls_as_the_held_object_is_driven_toward_the_pipe() -> None:
    cell = load_cell("pipe")
    p0 = np.array(cell.object.initial_pose.position)
    t_imp, cr, dmin = [], [], []
    for dy in np.linspace(0.0, 0.1, 6):  # the pipe's axis is at y = 0, the object starts at y = −0.2
        ev = make_evaluator(cell)
        e = ev.evaluate(holder_input(ev, line_trajectory(p0 + np.array([0.0, dy, 0.0]), [0.0, 0.1, 0.0]))).robots[
            "R1"
        ]
        t_imp.append(e.t_imp_s)
        cr.append(e.CR)
        dmin.append(e.min_distance_m)
    assert np.all(np.diff(dmin) < 0.0)
    assert np.all(np.diff(t_imp) <= 0.0)
    assert t_imp[0] > t_imp[3] > 0.0
    assert np.all(np.diff(cr) <= 0.0)
    assert cr[0] > 0.0
    assert cr[-1] == 0.0


def test_phi_falls_toward_a_singularity_as_the_arm_stretches() -> None:
    cell = load_cell("inspection")
    p0 = np.array(cell.object.initial_pose.position)
    phi, reasons = [], []
    # R1 stands at y = −0.6: +y stretches it. The guard looks at the 68 % core of each Ω (prior d = 10 mm):
    # its samples cross σ_threshold between 6 and 8 cm of stretch
    for dy in np.linspace(0.0, 0.08, 5):
        ev = make_evaluator(cell)
        e = ev.evaluate(holder_input(ev, line_trajectory(p0 + np.array([0.0, dy, 0.0]), [0.0, 0.1, 0.0]))).robots[
            "R1"
        ]
        phi.append(e.Phi)
        reasons.append(e.reason)
    assert np.all(np.diff(phi) <= 0.0)
    assert phi[0] > phi[1] > phi[2] > 0.0
    assert phi[-1] == 0.0
    assert reasons[-1] == "singularity"


def test_the_literal_guard_on_every_sample_fires_earlier_than_the_core() -> None:
    """At 5 cm of stretch R1's predicted means keep σ_min ≥ 0.042 (2× σ_threshold): only the far corners of
    the ±2σ sample box dip below it. The paper's literal reading zeroes Φ there; the core guard keeps Φ > 0."""
    cell = load_cell("inspection")
    p0 = np.array(cell.object.initial_pose.position)
    out = {}
    for mode in ("core", "every_sample"):
        ev = make_evaluator(cell)
        ev = Evaluator(cell, ev.arms, ev.scene, singularity_guard=mode)
        out[mode] = ev.evaluate(
            holder_input(ev, line_trajectory(p0 + np.array([0.0, 0.05, 0.0]), [0.0, 0.1, 0.0]))
        ).robots["R1"]
    assert out["every_sample"].Phi == 0.0
    assert out["every_sample"].reason == "singularity"
    assert out["core"].Phi > 0.1
    assert out["core"].reason is None


def _switches_at_boundary(k: float, cycles: int = 20) -> int:
    """Cycles at the boundary between the arms (object jittering 2 mm about the cell's symmetry plane);
    whichever robot is selected holds the object in the next cycle. Returns the number of transfers."""
    cell = load_cell("inspection")
    cell.method.selection.hysteresis_k = k
    ev = make_evaluator(cell)
    p0 = np.array(cell.object.initial_pose.position)
    T_s = cell.method.timing.selection_period_s
    holder, switches = "R1", 0
    for c in range(cycles):
        t = np.arange(c, c + 12, dtype=np.float64) * T_s
        P = np.tile(p0, (12, 1))
        P[:, 1] += 0.002 * np.sin(2.0 * np.pi * t / 1.5)
        res = ev.evaluate(
            holder_input(ev, OperatorTrajectory(t, P, np.tile([1.0, 0, 0, 0], (12, 1))), holder=holder)
        )
        if res.selected is not None and res.selected != holder:
            switches, holder = switches + 1, res.selected
    return switches


def test_hysteresis_stops_ping_pong_at_a_boundary() -> None:
    plain = _switches_at_boundary(1.0)
    hyst = _switches_at_boundary(1.3)
    assert plain >= 3  # without hysteresis the arms hand the object back and forth
    assert hyst <= 1
    assert hyst < plain


def _compare(ev: Evaluator, inp: EvaluationInput) -> None:
    ref = evaluate_reference(ev, inp)  # before evaluate: the same predictor state
    res = ev.evaluate(inp)
    assert res.selected == ref.selected
    for rid, e in res.robots.items():
        r = ref.robots[rid]
        assert e.grasp == r.grasp, rid
        for name in ("RJ", "Phi", "CR", "t_imp_s", "availability", "Reval", "Q"):
            assert getattr(e, name) == pytest.approx(getattr(r, name), abs=1e-9), (rid, name)
        assert e.t_transf_s == pytest.approx(r.t_transf_s, abs=1e-9)
        np.testing.assert_allclose(e.J_bar, r.J_bar, atol=1e-9)
        assert (e.reason is None) == (r.reason is None)


@pytest.mark.parametrize(
    ("cell_name", "samples_current", "cr_scale"),
    [
        ("inspection", 16, "horizon"),
        ("pipe", 16, "horizon"),
        ("inspection", 7, "horizon"),
        ("pipe", 16, "best_available"),
    ],
)
def test_batched_evaluator_equals_a_plain_per_sample_loop(
    cell_name: str, samples_current: int, cr_scale: str
) -> None:
    cell = load_cell(cell_name)
    cell.method.collision.cr_scale = cr_scale  # type: ignore[assignment]
    cell.method.dexterity.samples_next = 6  # keep the slow loop short; M ≠ N exercises separate sources
    cell.method.dexterity.samples_current = samples_current if samples_current != 16 else 6
    ev = make_evaluator(cell)
    rng = np.random.default_rng(7)
    p0 = np.array(cell.object.initial_pose.position)
    T_s = cell.method.timing.selection_period_s
    home = np.array(cell.robots[1].home_q)
    for c in range(4):  # a wandering operator: learnt deviations and Reval slopes change cycle to cycle
        t = np.arange(c, c + 12, dtype=np.float64) * T_s
        P = p0 + np.cumsum(rng.normal(0.0, 0.004, (12, 3)), axis=0) - [0.0, 0.0, 0.0]
        P -= P[-1] - p0 - rng.normal(0.0, 0.01, 3)
        w = np.cumsum(rng.normal(0.0, 0.01, (12, 3)), axis=0)
        q = np.concatenate([np.ones((12, 1)), 0.5 * w], axis=1)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        traj = OperatorTrajectory(t, P, q)
        inp = holder_input(ev, traj, q_others={cell.robots[1].id: home + rng.normal(0.0, 0.1, 6)})
        _compare(ev, inp)
    # nobody holding: every robot on every grasp
    inp0 = holder_input(ev, line_trajectory(p0, [0.0, 0.0, 0.0], t_end=10.0))
    free = EvaluationInput(
        time_s=10.0,
        robots=tuple(RobotInput(r.robot_id, r.q, False, None) for r in inp0.robots),
        trajectory=inp0.trajectory,
        active_id=None,
        T_world_object=inp0.T_world_object,
    )
    _compare(ev, free)


@pytest.mark.parametrize("held", [False, True])
def test_a_still_object_in_a_symmetric_cell_stays_with_its_holder(held: bool) -> None:
    """The inspection cell is mirror-symmetric: at the start both arms score alike. Nothing approaches the
    holder (still operator, or held), so neither the hysteresis nor the urgency rule may hand it over."""
    p0, ev = _initial("inspection")
    holder = ev.cell.object.initial_holder or ev.cell.robots[0].id
    for cycle in range(20):
        traj = line_trajectory(p0, [0.0, 0.0, 0.0], t_end=1.0 + 0.144 * cycle)
        inp = dataclasses.replace(holder_input(ev, traj), object_held=held)
        res = ev.evaluate(inp)
        assert res.selected == holder, f"cycle {cycle}: handed to {res.selected} with nothing approaching"


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ("nan_joint", "6 finite values"),
        ("short_joints", "6 finite values"),
        ("unknown_robot", "unknown robot"),
        ("bad_pose", "orthonormal"),
    ],
)
def test_a_bad_input_raises_and_changes_nothing(bad: str, message: str) -> None:
    """The rejected cycle leaves no trace: the next cycles equal those of an evaluator that never saw it
    (nothing learnt by the predictor, the deviations or the Reval histories; a prediction it recorded would
    be scored k cycles later, so the comparison runs past the horizon)."""
    p0, ev = _initial("inspection")
    _, fresh = _initial("inspection")
    step = np.array([0.0, 0.002, 0.0])  # 2 mm per cycle along y: 0.014 m/s
    trajs = [line_trajectory(p0 + c * step, [0.0, 0.014, 0.0], t_end=0.144 * (11 + c)) for c in range(10)]
    good = [holder_input(ev, t) for t in trajs]
    for inp in good[:2]:
        ev.evaluate(inp)
        fresh.evaluate(inp)
    g = good[2]  # rejected: the next cycles must not have learnt from its trajectory either
    r0 = g.robots[0]
    if bad == "nan_joint":
        robots = (dataclasses.replace(r0, q=np.where(np.arange(6) == 2, np.nan, r0.q)), *g.robots[1:])
        inp_bad = dataclasses.replace(g, robots=robots)
    elif bad == "short_joints":
        inp_bad = dataclasses.replace(g, robots=(dataclasses.replace(r0, q=r0.q[:5]), *g.robots[1:]))
    elif bad == "unknown_robot":
        inp_bad = dataclasses.replace(g, robots=(*g.robots, dataclasses.replace(r0, robot_id="R9", holding=False)))
    else:
        T = np.array(g.T_world_object)
        T[0, 0] = 2.0
        inp_bad = dataclasses.replace(g, T_world_object=T)
    with pytest.raises(ValueError, match=message):
        ev.evaluate(inp_bad)
    for inp in good[3:]:
        a, b = ev.evaluate(inp), fresh.evaluate(inp)
        assert a.selected == b.selected
        for rid in a.robots:
            ea, eb = a.robots[rid], b.robots[rid]
            assert (ea.Reval, ea.Q, ea.dReval_dt, ea.Phi, ea.RJ, ea.CR) == (
                eb.Reval,
                eb.Q,
                eb.dReval_dt,
                eb.Phi,
                eb.RJ,
                eb.CR,
            )
        np.testing.assert_array_equal(a.prediction.std, b.prediction.std)
