"""The urgency rule of robots.selection.decision_function: select the other robot before it is too late."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from robots.selection.decision_function import SelectionCandidate, SelectionInputError, select_robot


def _pair(av_other: float) -> list[SelectionCandidate]:
    return [
        SelectionCandidate("R1", 0.5, 0.0),
        SelectionCandidate("R2", 0.45, 0.0, availability=av_other),
    ]


def test_hysteresis_keeps_the_active_robot_while_the_other_has_time() -> None:
    sel = select_robot(_pair(0.8), active_id="R1", A=0.9, hysteresis_k=1.3, urgency_availability=0.3)
    assert sel.selected == "R1"
    assert not sel.urgent


def test_the_other_robot_is_selected_when_its_availability_runs_out() -> None:
    sel = select_robot(_pair(0.1), active_id="R1", A=0.9, hysteresis_k=1.3, urgency_availability=0.3)
    assert sel.selected == "R2"
    assert sel.urgent


def test_without_the_rule_the_paper_s_argmax_decides() -> None:
    assert select_robot(_pair(0.1), active_id="R1", A=0.9, hysteresis_k=1.3).selected == "R1"


def test_an_unavailable_or_late_robot_is_never_selected_by_urgency() -> None:
    late = [SelectionCandidate("R1", 0.5, 0.0), SelectionCandidate("R2", 0.45, 0.0, availability=-0.2)]
    assert select_robot(late, active_id="R1", A=0.9, hysteresis_k=1.3, urgency_availability=0.3).selected == "R1"
    off = [
        SelectionCandidate("R1", 0.5, 0.0),
        SelectionCandidate("R2", 0.45, 0.0, available=False, availability=0.1, reason="faulted: x"),
    ]
    assert select_robot(off, active_id="R1", A=0.9, hysteresis_k=1.3, urgency_availability=0.3).selected == "R1"


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan")])
def test_a_bad_threshold_is_refused(bad: float) -> None:
    with pytest.raises(SelectionInputError):
        select_robot(_pair(0.5), active_id="R1", A=0.9, hysteresis_k=1.3, urgency_availability=bad)


@given(av=st.floats(0.0, 1.0), threshold=st.floats(0.01, 1.0), r2=st.floats(0.01, 1.0))
def test_urgency_selects_exactly_when_av_is_below_the_threshold(av: float, threshold: float, r2: float) -> None:
    cands = [SelectionCandidate("R1", 1.0, 0.0), SelectionCandidate("R2", r2, 0.0, availability=av)]
    sel = select_robot(cands, active_id="R1", A=1.0, hysteresis_k=1.3, urgency_availability=threshold)
    assert sel.selected == ("R2" if av < threshold else "R1")
