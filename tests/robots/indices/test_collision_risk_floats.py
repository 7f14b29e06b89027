"""Eqs. (9)–(10) in plain floats (the evaluator's per-robot form) equal the batched numpy reference."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.indices.collision_risk import availability, availability_of, collision_risk, collision_risk_of

times = st.lists(st.floats(0.0, 10.0), min_size=1, max_size=6)


@settings(max_examples=100, deadline=None)
@given(t_imp=times, others=st.lists(st.floats(0.0, 10.0), max_size=6))
def test_collision_risk_of_equals_collision_risk(t_imp: list[float], others: list[float]) -> None:
    top = max(t_imp + others)
    expected = collision_risk(np.array([*t_imp, top]))[:-1]
    assert collision_risk_of(t_imp, top) == expected.tolist()


@settings(max_examples=100, deadline=None)
@given(
    t_transf=st.lists(st.one_of(st.floats(0.0, 10.0), st.just(float("inf"))), min_size=1, max_size=6),
    t_imp_selected=st.one_of(st.just(0.0), st.floats(0.0, 10.0)),
    is_active=st.booleans(),
)
def test_availability_of_equals_availability(
    t_transf: list[float], t_imp_selected: float, is_active: bool
) -> None:
    t = np.array(t_transf)
    finite = np.isfinite(t)
    av = availability(np.where(finite, t, 0.0), t_imp_selected, is_active=np.full(t.size, is_active))
    expected = np.where(finite, np.maximum(av, -1.0), -1.0)  # what the evaluator made of it
    assert availability_of(t_transf, t_imp_selected, is_active=is_active) == expected.tolist()
