"""A still operator does not shrink Φ (issue 11, item 9): the learnt deviations are floored at half their
prior (PredictionConfig.deviation_floor_fraction), so Φ does not fall 0.154 → 0.067 in five cycles at a fixed
pose and jump back when the operator moves again (a spurious dReval/dt)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from config.loader import load_cell
from robots.selection.selection_result import OperatorTrajectory

sys.path.insert(0, str(Path(__file__).parent))
from evaluator_helpers import holder_input, line_trajectory, make_evaluator

T_S = 0.144


def _resumed(p0: np.ndarray, t_end: float, moved_steps: int) -> OperatorTrajectory:
    """12 samples at a fixed pose whose last ``moved_steps`` move at 5 cm/s along +y."""
    n = 12
    t = t_end - (n - 1 - np.arange(n)) * T_S
    p = np.tile(p0, (n, 1))
    p[:, 1] += 0.05 * T_S * np.maximum(0, np.arange(n) - (n - 1 - moved_steps))
    return OperatorTrajectory(t, p, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))


def _phi_and_slope(fraction: float) -> tuple[list[float], list[float]]:
    cell = load_cell("inspection")
    cell.method.prediction.deviation_floor_fraction = fraction
    ev = make_evaluator(cell)
    p0 = np.array(cell.object.initial_pose.position)
    phi, slope = [], []
    for c in range(12):
        t_end = 2.0 + c * T_S
        traj = line_trajectory(p0, [0.0, 0.0, 0.0], t_end=t_end) if c < 9 else _resumed(p0, t_end, c - 8)
        e = ev.evaluate(holder_input(ev, traj)).robots["R1"]
        phi.append(e.Phi)
        slope.append(e.dReval_dt)
    return phi, slope


def test_phi_stays_put_while_the_operator_holds_still_and_when_the_motion_resumes() -> None:
    phi, slope = _phi_and_slope(0.5)
    assert phi[0] > 0.1
    assert max(abs(p / phi[0] - 1.0) for p in phi) < 0.1, phi
    assert max(abs(s) for s in slope) < 0.02, slope  # [1/s]
    # without the floor (the unfloored running RMS) the same run loses more than half of Φ, then jumps back
    phi0, slope0 = _phi_and_slope(0.0)
    assert min(phi0) < 0.5 * phi0[0]
    assert max(abs(s) for s in slope0) > 0.05
