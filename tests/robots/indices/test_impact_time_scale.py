"""Eq. (10)'s denominator (robots.indices.impact_time_scale), alone and as the operator reads CR."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from config.loader import load_cell
from robots.indices.impact_time_scale import impact_time_scale

sys.path.insert(0, str(Path(__file__).parents[1] / "selection"))
from evaluator_helpers import holder_input, line_trajectory, make_evaluator


def test_the_paper_scale_is_the_best_eligible_impact_time_never_an_ineligible_one() -> None:
    cands = [
        (np.array([1.5]), np.array([True])),  # the active robot
        (np.array([5.0, 2.0, 0.0]), np.array([False, True, False])),  # grasp 0 cannot take over in time
    ]
    assert impact_time_scale(cands, mode="best_available", t_max_s=5.0) == 2.0
    assert impact_time_scale(cands, mode="horizon", t_max_s=5.0) == 5.0
    nobody = [(t, np.zeros_like(e)) for t, e in cands]  # nothing can be selected: the best of all, for display
    assert impact_time_scale(nobody, mode="best_available", t_max_s=5.0) == 5.0
    assert impact_time_scale([], mode="best_available", t_max_s=5.0) == 0.0
    with pytest.raises(ValueError, match="cr_scale"):
        impact_time_scale(cands, mode="max", t_max_s=5.0)


@pytest.mark.parametrize("cr_scale", ["horizon", "best_available"])
def test_a_lone_holder_driven_toward_the_pipe_sees_cr_fall_only_on_the_absolute_scale(cr_scale: str) -> None:
    """R2 faulted: R1 is the only robot that can hold the object. On the paper's relative scale its CR is
    t'_imp / t'_imp = 1 until the contact, however close the pipe; on T_max it falls as the pipe nears."""
    cell = load_cell("pipe")
    cell.method.collision.cr_scale = cr_scale  # type: ignore[assignment]
    p0 = np.array(cell.object.initial_pose.position)
    t_imp, cr = [], []
    for dy in np.linspace(0.0, 0.06, 4):  # toward the pipe's axis (y = 0) from y = −0.2
        ev = make_evaluator(cell)
        inp = holder_input(
            ev, line_trajectory(p0 + np.array([0.0, dy, 0.0]), [0.0, 0.1, 0.0]), faults={"R2": "off"}
        )
        e = ev.evaluate(inp).robots["R1"]
        t_imp.append(e.t_imp_s)
        cr.append(e.CR)
    assert np.all(np.diff(t_imp) < 0.0)
    assert 0.0 < t_imp[-1] < cell.method.collision.t_max_s
    if cr_scale == "horizon":
        np.testing.assert_allclose(cr, np.array(t_imp) / cell.method.collision.t_max_s)
        assert np.all(np.diff(cr) < 0.0)
    else:
        np.testing.assert_allclose(cr, 1.0)
