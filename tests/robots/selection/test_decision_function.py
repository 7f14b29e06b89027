"""§IV: the A/B map, dReval/dt, Eq. (12) with hysteresis, Eq. (13), and the optional k tuner."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from config.schema import SelectionConfig
from robots.selection.decision_function import (
    HysteresisTuner,
    RevalHistory,
    SelectionCandidate,
    SelectionInputError,
    accel_weights,
    decision_value,
    operator_speed_scale,
    reval_slope,
    select_robot,
)

T_S = 0.144
CFG = SelectionConfig(accel_low=0.2, accel_high=2.0, a_max=0.9, a_min=0.5, hysteresis_k=1.3, slope_cycles=5)


def test_ab_map_end_points_and_clamping() -> None:
    for acc in (0.0, 0.1, 0.2):
        a_w, b_w = accel_weights(acc, CFG)
        assert a_w == pytest.approx(0.9)
        assert b_w == pytest.approx(0.1)
    for acc in (2.0, 5.0, 100.0):
        a_w, b_w = accel_weights(acc, CFG)
        assert a_w == pytest.approx(0.5)
        assert b_w == pytest.approx(0.5)
    A_mid, B_mid = accel_weights(1.1, CFG)  # half way
    assert A_mid == pytest.approx(0.7)
    assert A_mid + B_mid == pytest.approx(1.0)


@given(st.floats(0.0, 10.0), st.floats(0.0, 10.0))
def test_a_falls_as_acceleration_rises(a1: float, a2: float) -> None:
    lo, hi = sorted((a1, a2))
    A_lo, B_lo = accel_weights(lo, CFG)
    A_hi, _ = accel_weights(hi, CFG)
    assert A_hi <= A_lo + 1e-15
    assert 0.5 - 1e-12 <= A_hi <= 0.9 + 1e-12
    assert A_lo + B_lo == pytest.approx(1.0)


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf])
def test_ab_map_refuses_bad_acceleration(bad: float) -> None:
    with pytest.raises(SelectionInputError):
        accel_weights(bad, CFG)


def test_reval_slope_is_the_least_squares_slope_of_the_last_cycles() -> None:
    t = np.arange(10) * T_S
    r = np.r_[np.full(5, 0.9), 0.8 - 0.5 * (t[5:] - t[5])]  # flat, then falling at 0.5 /s
    assert reval_slope(t, r, cycles=5) == pytest.approx(-0.5)
    assert reval_slope(t[:5], r[:5], cycles=5) == pytest.approx(0.0)
    # noisy line: LS slope equals numpy's polyfit
    rng = np.random.default_rng(1)
    r_noisy = 0.3 + 0.2 * t + rng.normal(0, 0.01, t.size)
    assert reval_slope(t, r_noisy, cycles=7) == pytest.approx(np.polyfit(t[-7:], r_noisy[-7:], 1)[0])
    assert reval_slope(t[:1], r[:1], cycles=5) == 0.0


def test_reval_history_is_bounded_and_feeds_the_slope() -> None:
    h = RevalHistory(max_len=8)
    for i in range(20):
        h.append(i * T_S, 0.1 * i)
    assert len(h) == 8
    assert h.slope(cycles=5) == pytest.approx(0.1 / T_S)
    h.append(19 * T_S, 5.0)  # same time replaces
    assert len(h) == 8
    assert h.values[-1] == 5.0
    with pytest.raises(SelectionInputError, match="backwards"):
        h.append(0.0, 0.5)
    assert h.values[-1] == 5.0  # refused input changed nothing


def test_eq12_values_and_hysteresis_factor() -> None:
    assert decision_value(0.6, 0.2, A=0.9) == pytest.approx(0.9 * 0.6 + 0.1 * 0.2)
    assert decision_value(0.6, 0.2, A=0.9, k_i=1.3) == pytest.approx(1.3 * (0.9 * 0.6 + 0.1 * 0.2))
    # a negative bracket: the active robot is still favoured (divided by k), unless literal
    neg = decision_value(0.1, -2.0, A=0.5)
    assert neg < 0.0
    assert decision_value(0.1, -2.0, A=0.5, k_i=1.3) > neg
    assert decision_value(0.1, -2.0, A=0.5, k_i=1.3, literal=True) < neg
    with pytest.raises(SelectionInputError):
        decision_value(0.5, 0.0, A=1.5)
    with pytest.raises(SelectionInputError):
        decision_value(0.5, 0.0, A=0.5, k_i=0.9)


def _run(
    reval_1: np.ndarray, reval_2: np.ndarray, *, hysteresis_k: float, acceleration: float = 0.1
) -> list[str | None]:
    """Simulate the selection cycle: histories, slopes, A from the acceleration, Eq. (12)–(13)."""
    histories = {"R1": RevalHistory(), "R2": RevalHistory()}
    A, _ = accel_weights(acceleration, CFG)
    active: str | None = "R1"
    selected: list[str | None] = []
    for i, (r1, r2) in enumerate(zip(reval_1, reval_2, strict=True)):
        t = i * T_S
        cands = []
        for rid, r in (("R1", r1), ("R2", r2)):
            histories[rid].append(t, r)
            cands.append(SelectionCandidate(rid, r, histories[rid].slope(cycles=CFG.slope_cycles)))
        sel = select_robot(cands, active_id=active, A=A, hysteresis_k=hysteresis_k)
        active = sel.selected
        selected.append(active)
    return selected


def _switches(seq: list[str | None]) -> int:
    return sum(a != b for a, b in itertools.pairwise(seq))


def test_hysteresis_stops_ping_pong_within_the_margin() -> None:
    # both Reval around 0.5, crossing back and forth by ±0.04 (well inside a 30 % margin)
    t = np.arange(100) * T_S
    rng = np.random.default_rng(3)
    wobble = 0.04 * np.sin(2 * np.pi * t / 1.5) + rng.normal(0, 0.005, t.size)
    r1, r2 = 0.5 + wobble, 0.5 - wobble
    assert _switches(_run(r1, r2, hysteresis_k=1.0)) >= 10  # without hysteresis: ping-pong
    seq = _run(r1, r2, hysteresis_k=CFG.hysteresis_k)
    assert _switches(seq) == 0
    assert set(seq) == {"R1"}


def test_hysteresis_allows_a_switch_when_the_difference_is_large() -> None:
    n = 40
    r1 = np.r_[np.full(20, 0.7), np.linspace(0.7, 0.2, 10), np.full(10, 0.2)]
    r2 = np.full(n, 0.6)
    seq = _run(r1, r2, hysteresis_k=CFG.hysteresis_k)
    assert seq[0] == "R1"
    assert seq[-1] == "R2"
    assert _switches(seq) == 1
    # with k = 1.3 R1 is kept while 1.3·0.9·R1 (+ slope term) beats 0.9·0.6: it switches late, not at 0.6
    first_r2 = seq.index("R2")
    assert r1[first_r2] < 0.5


def test_unavailable_robots_are_never_chosen() -> None:
    cands = [
        SelectionCandidate("R1", 0.2, 0.0),
        SelectionCandidate("R2", 0.95, 0.0, available=False, reason="faulted: link lost"),
    ]
    sel = select_robot(cands, active_id="R2", A=0.9, hysteresis_k=1.3)
    assert sel.selected == "R1"
    assert sel.Q["R2"] > sel.Q["R1"]  # computed for display, still not chosen
    # Reval = 0 is never chosen either, even when its Q (trend) is the highest
    cands = [SelectionCandidate("R1", 0.0, 5.0, reason="joint limit J3"), SelectionCandidate("R2", 0.1, -0.1)]
    assert select_robot(cands, active_id=None, A=0.5, hysteresis_k=1.3).selected == "R2"


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.0, 1.0), st.floats(-3.0, 3.0), st.booleans()),
        min_size=1,
        max_size=5,
    ),
    st.floats(0.0, 1.0),
)
def test_selected_robot_is_available_with_positive_reval(rows: list[tuple[float, float, bool]], A: float) -> None:
    cands = [SelectionCandidate(f"R{i}", r, d, available=av) for i, (r, d, av) in enumerate(rows)]
    sel = select_robot(cands, active_id="R0", A=A, hysteresis_k=1.3)
    ok = [c for c in cands if c.available and c.reval > 0.0]
    if not ok:
        assert sel.selected is None
        assert sel.hold_reason
    else:
        chosen = next(c for c in cands if c.robot_id == sel.selected)
        assert chosen in ok
        assert sel.Q[chosen.robot_id] == max(sel.Q[c.robot_id] for c in ok)


def test_all_zero_holds_with_a_reason() -> None:
    cands = [
        SelectionCandidate("R1", 0.0, 0.0, reason="joint limit J3"),
        SelectionCandidate("R2", 0.0, 0.0, available=False, reason="collision with pipe"),
    ]
    sel = select_robot(cands, active_id="R1", A=0.9, hysteresis_k=1.3)
    assert sel.selected is None
    assert sel.hold_reason is not None
    assert "R1: joint limit J3" in sel.hold_reason
    assert "R2: collision with pipe" in sel.hold_reason


def test_duplicate_ids_are_refused() -> None:
    with pytest.raises(SelectionInputError, match="unique"):
        select_robot(
            [SelectionCandidate("R1", 0.5, 0.0), SelectionCandidate("R1", 0.4, 0.0)],
            active_id=None,
            A=0.9,
            hysteresis_k=1.3,
        )


def test_auto_hysteresis_off_keeps_the_configured_k() -> None:
    tuner = HysteresisTuner(CFG)
    for i in range(10):
        assert tuner.note_transfer(i * 0.3) == CFG.hysteresis_k
    assert tuner.k(5.0) == CFG.hysteresis_k


def test_auto_hysteresis_raises_k_on_fast_transfers_and_decays_back() -> None:
    cfg = CFG.model_copy(update={"auto_hysteresis": True})
    tuner = HysteresisTuner(cfg, min_transfer_interval_s=3.0, decay_time_s=10.0, k_max=3.0)
    tuner.note_transfer(0.0)
    assert tuner.k(0.0) == pytest.approx(1.3)  # a first transfer says nothing about the rate
    k1 = tuner.note_transfer(0.5)
    k2 = tuner.note_transfer(1.0)
    assert 1.3 < k1 < k2 <= 3.0
    # slow transfers do not raise k; it decays toward the configured k
    assert tuner.k(100.0) == pytest.approx(1.3, abs=1e-3)
    assert tuner.note_transfer(100.0) == pytest.approx(1.3, abs=1e-3)
    # the cap holds under a burst
    for i in range(50):
        tuner.note_transfer(200.0 + 0.144 * i)
    assert tuner.k(200.0 + 0.144 * 49) <= 3.0 + 1e-12


# ---------------------------------------------------------------- look-ahead rule and operator slowdown


def _c(rid: str, *, trouble: float = math.inf, t_transf: float = 0.0, reval: float = 0.1, available: bool = True):
    return SelectionCandidate(rid, reval, 0.0, available=available, time_to_trouble_s=trouble, t_transf_s=t_transf)


def test_lookahead_hands_over_before_the_active_arm_meets_trouble_despite_the_hysteresis() -> None:
    # R1 (active) is far better by Eq. (12) but meets a joint limit in 1.0 s; R2 needs 0.8 s + 0.5 s margin
    cands = [_c("R1", trouble=1.0, reval=0.5), _c("R2", trouble=6.0, t_transf=0.8, reval=0.05)]
    sel = select_robot(cands, active_id="R1", A=0.9, hysteresis_k=1.3, lookahead_margin_s=0.5)
    assert sel.selected == "R2"
    assert sel.urgent
    # with time to spare (trouble in 3 s), Eq. (13) and the hysteresis keep R1
    cands[0] = _c("R1", trouble=3.0, reval=0.5)
    assert select_robot(cands, active_id="R1", A=0.9, hysteresis_k=1.3, lookahead_margin_s=0.5).selected == "R1"
    # off: the paper's rule alone
    cands[0] = _c("R1", trouble=1.0, reval=0.5)
    assert select_robot(cands, active_id="R1", A=0.9, hysteresis_k=1.3).selected == "R1"


def test_lookahead_takes_the_successor_whose_window_lasts_longest_and_never_a_shorter_one() -> None:
    cands = [
        _c("R1", trouble=1.0),
        _c("R2", trouble=0.9, t_transf=0.5),  # its window closes before R1's trouble: no successor
        _c("R3", trouble=2.0, t_transf=0.6),
        _c("R4", trouble=5.0, t_transf=0.7),
        _c("R5", trouble=9.0, t_transf=0.7, available=False),
    ]
    assert select_robot(cands, active_id="R1", A=0.9, hysteresis_k=1.3, lookahead_margin_s=0.5).selected == "R4"
    only_shorter = [_c("R1", trouble=1.0), _c("R2", trouble=0.9, t_transf=0.5, reval=0.9)]
    sel = select_robot(only_shorter, active_id="R1", A=0.9, hysteresis_k=1.3, lookahead_margin_s=0.5)
    assert sel.selected == "R2"  # Eq. (13) itself (R2's Q beats k·Q of R1), not the look-ahead
    assert not sel.urgent


def test_operator_is_slowed_so_that_the_handover_fits_and_recovers_gradually() -> None:
    cands = [_c("R1", trouble=0.65), _c("R2", trouble=8.0, t_transf=0.8)]
    s = operator_speed_scale(cands, active_id="R1", margin_s=0.5, previous=1.0, minimum=0.2)
    assert s == pytest.approx(0.65 / 1.3)
    # observed at the slowed speed the trouble is twice as far: the scale stays where it fits
    cands[0] = _c("R1", trouble=1.3 * 0.99)
    assert operator_speed_scale(cands, active_id="R1", margin_s=0.5, previous=s, minimum=0.2) == pytest.approx(
        s * 0.99
    )
    # never below the minimum
    cands[0] = _c("R1", trouble=0.01)
    assert operator_speed_scale(cands, active_id="R1", margin_s=0.5, previous=1.0, minimum=0.2) == 0.2
    # trouble gone: back up by at most 1.25× a cycle, never above 1
    clear = [_c("R1"), _c("R2", t_transf=0.8)]
    assert operator_speed_scale(clear, active_id="R1", margin_s=0.5, previous=0.4, minimum=0.2) == pytest.approx(
        0.5
    )
    assert operator_speed_scale(clear, active_id="R1", margin_s=0.5, previous=0.9, minimum=0.2) == 1.0
    # nobody to hand over to: slowing would only delay the hold
    alone = [_c("R1", trouble=0.3), _c("R2", trouble=0.2, t_transf=0.8)]
    assert operator_speed_scale(alone, active_id="R1", margin_s=0.5, previous=1.0, minimum=0.2) == 1.0
