"""IndexHistory: a 30 s window of the indices per arm, transfers marked where the operator would see them."""

from __future__ import annotations

import numpy as np
import pytest

from console.index_graphs import IndexHistory


def state(cycle: int, t: float, active: str, phase: str = "none", rj: float | None = 0.5) -> dict:
    robots = [
        {"id": "R1", "RJ": rj, "Phi": 0.4, "CR": 0.1, "Reval": 0.3, "Q": 0.39},
        {"id": "R2", "RJ": 0.7, "Phi": 0.2, "CR": 0.0, "Reval": 0.2, "Q": 0.2},
    ]
    return {"cycle": cycle, "time": t, "active": active, "transfer": {"phase": phase}, "robots": robots}


def test_window_keeps_the_last_30_seconds_and_ignores_repeats() -> None:
    h = IndexHistory(["R1", "R2"])
    for i in range(400):  # 400 cycles of 0.144 s = 57.6 s
        assert h.push(state(i, i * 0.144, "R1"))
    assert not h.push(state(399, 399 * 0.144, "R1")), "the same cycle twice is drawn once"
    t, r1, r2, marks = h.series("RJ")
    assert t[-1] == 0.0
    assert t[0] >= -30.0 - 1e-9
    assert len(t) == int(30.0 / 0.144) + 1
    np.testing.assert_allclose(r1, 0.5)
    np.testing.assert_allclose(r2, 0.7)
    assert np.isnan(marks).all(), "no transfer, no mark"


def test_transfers_are_marked_once_at_their_start_and_nulls_are_gaps() -> None:
    h = IndexHistory(["R1", "R2"])
    h.push(state(0, 0.0, "R1", rj=None))
    h.push(state(1, 0.144, "R1", phase="approach"))
    h.push(state(2, 0.288, "R1", phase="grasp"))
    h.push(state(3, 0.432, "R2", phase="none"))  # the active arm changed: marked too
    h.push(state(4, 0.576, "R2"))
    _, r1, _, marks = h.series("RJ")
    assert np.isnan(r1[0]), "an index not evaluated yet is a gap, not a zero"
    assert list(np.isfinite(marks)) == [False, True, False, True, False]
    np.testing.assert_allclose(h.transfer_times(), [0.144, 0.432])
    with pytest.raises(KeyError):
        h.series("nope")
