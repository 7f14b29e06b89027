"""§V's criterion on signals of known spectrum, and the period it implies."""

from __future__ import annotations

import numpy as np
import pytest

from server.analysis.spectral_analysis import (
    highest_significant_frequency,
    selection_period,
    velocity_spectrum,
)

DT = 0.018


def _signal(components: list[tuple[float, float]], seconds: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, seconds, DT)
    x = sum(a * np.sin(2 * np.pi * f * t) for a, f in components)
    return t, np.stack([x, 0.5 * x, np.zeros_like(x)], axis=1)


def test_the_papers_operator_gives_the_papers_period() -> None:
    """§V: highest significant frequency 1.3 Hz → 6.5 Hz → 0.154 s → 0.144 s (8 × 18 ms)."""
    t, p = _signal([(0.05, 0.2), (0.01, 1.3)])
    s = velocity_spectrum("x", t, p, DT)
    assert s.highest_frequency_hz == pytest.approx(1.3, abs=0.05)
    assert selection_period(s.highest_frequency_hz, DT) == pytest.approx(0.144)


def test_a_component_below_five_percent_of_the_velocity_power_is_not_significant() -> None:
    # velocity amplitudes: 0.2 Hz · 0.05 m → 0.063 m/s; 3 Hz · 0.0003 m → 0.0057 m/s: 0.8 % of the power
    t, p = _signal([(0.05, 0.2), (0.0003, 3.0)])
    assert velocity_spectrum("x", t, p, DT).highest_frequency_hz == pytest.approx(0.2, abs=0.05)
    # the same component 10× larger: 45 % of the power, and it sets the frequency
    t, p = _signal([(0.05, 0.2), (0.003, 3.0)])
    assert velocity_spectrum("x", t, p, DT).highest_frequency_hz == pytest.approx(3.0, abs=0.05)


def test_selection_period_rounds_down_to_the_comm_period() -> None:
    assert selection_period(1.3, 0.018) == pytest.approx(0.144)
    assert selection_period(1.0, 0.018) == pytest.approx(0.198)  # 0.2 s → 11 × 18 ms
    assert selection_period(20.0, 0.018) == pytest.approx(0.018)  # never below one T_c
    with pytest.raises(ValueError, match="did not move"):
        selection_period(0.0, 0.018)


def test_a_still_signal_has_no_significant_frequency() -> None:
    t = np.arange(0.0, 10.0, DT)
    s = velocity_spectrum("x", t, np.zeros((len(t), 3)), DT, still=1e-3)
    assert s.highest_frequency_hz is None
    assert highest_significant_frequency(s.frequencies_hz, s.power) == 0.0
