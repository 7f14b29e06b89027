"""The paper's §V from a recording: spectra of the operator's trajectory, of the object's and of the joints,
the highest significant frequency, and the selection period it implies.

§V: the recorded joint values and end-effector trajectories were Fourier-analysed; their highest significant
frequency was 1.3 Hz; sampling it 5 times per period gives 6.5 Hz, a period of 0.154 s, taken down to 0.144 s,
a multiple of the 18 ms communication period.

Here, each signal is resampled on a uniform grid of the communication period T_c (linear interpolation of the
recorded ticks), differentiated (the velocity: a position's constant offset and slow drift carry no
information about how fast the operator moves), Hann-windowed, and its one-sided power spectrum |FFT|² taken.
**Criterion**: the highest significant frequency of a signal is the smallest frequency below which
``POWER_FRACTION`` (95 %) of the velocity signal's power lies (summed over its components: x, y, z; or the
three angular rates; or the six joints). The signal that sets the selection period is the operator's
trajectory, the target pose the service integrates from the operator's input (``operator/target``): it is
what the selection cycle samples and §III-A predicts. Its linear and angular velocities are two signals
(their units differ); the session's highest significant frequency is the larger of the two (a signal whose
motion is negligible, RMS speed below ``STILL_*``, has none). The object's (the end effector's) and the
joints' spectra are reported beside it but do not set it: they add the product's own motion to the
operator's (a guard stop and the catch-up after it, a handover moving an idle arm at its speed limits).

Selection period: ``T_s = floor(1 / (SAMPLES_PER_PERIOD · f) / T_c) · T_c``, 5 samples per period of the
highest significant frequency f, rounded down to a multiple of T_c (at least one T_c).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

POWER_FRACTION = 0.95
"""Share of the velocity signal's power below the highest significant frequency."""
SAMPLES_PER_PERIOD = 5
"""§V: samples per period of the highest significant frequency."""
STILL_LINEAR_MPS = 1e-3
"""RMS linear speed below which the object is taken as not translating [m/s]."""
STILL_ANGULAR_RADPS = 1e-3
"""RMS angular speed below which the object is taken as not turning [rad/s]."""


@dataclass(frozen=True)
class Spectrum:
    """One signal's one-sided power spectrum and its highest significant frequency."""

    name: str
    frequencies_hz: Array
    """(F,) [Hz]."""
    power: Array
    """(F,) power of the velocity, summed over the signal's components [unit²/Hz, up to a constant]."""
    highest_frequency_hz: float | None
    """The criterion's frequency (module docstring); None for a still signal."""
    rms_speed: float
    """RMS of the velocity's norm [unit/s]."""


def uniform_resample(times_s: Array, values: Array, dt_s: float) -> tuple[Array, Array]:
    """Linear interpolation of ``values`` (n, d) at times ``times_s`` (n,) on a grid of step ``dt_s`` [s]."""
    t = np.asarray(times_s, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64).reshape(len(t), -1)
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, v = t[keep], v[keep]
    grid = np.arange(t[0], t[-1] + 0.5 * dt_s, dt_s)
    return grid, np.stack([np.interp(grid, t, v[:, j]) for j in range(v.shape[1])], axis=1)


def velocity_spectrum(
    name: str, times_s: Array, values: Array, dt_s: float, *, still: float = 0.0, unwrap: bool = False
) -> Spectrum:
    """The power spectrum of the velocity of ``values`` (n, d) sampled at ``times_s`` (n,) [s], on a grid of
    ``dt_s`` [s]; ``unwrap``: the values are angles (unwrapped before differentiating)."""
    if len(times_s) < 8:
        raise ValueError(f"{name}: {len(times_s)} samples are too few for a spectrum")
    _, v = uniform_resample(times_s, values, dt_s)
    if unwrap:
        v = np.unwrap(v, axis=0)
    vel = np.diff(v, axis=0) / dt_s
    return spectrum_of_velocity(name, vel, dt_s, still=still)


def spectrum_of_velocity(name: str, velocity: Array, dt_s: float, *, still: float = 0.0) -> Spectrum:
    """The power spectrum of a velocity signal (n, d) sampled every ``dt_s`` [s] (see module)."""
    vel = np.asarray(velocity, dtype=np.float64).reshape(len(velocity), -1)
    n = len(vel)
    window = np.hanning(n)[:, None]
    power: Array = np.sum(np.abs(np.fft.rfft(vel * window, axis=0)) ** 2, axis=1).astype(np.float64)
    freqs: Array = np.fft.rfftfreq(n, dt_s).astype(np.float64)
    rms = float(np.sqrt(np.mean(np.sum(vel**2, axis=1))))
    return Spectrum(name, freqs, power, highest_significant_frequency(freqs, power) if rms > still else None, rms)


def highest_significant_frequency(frequencies_hz: Array, power: Array, fraction: float = POWER_FRACTION) -> float:
    """The smallest frequency below which ``fraction`` of the total power lies [Hz]."""
    cumulative = np.cumsum(power)
    total = cumulative[-1]
    if not total > 0.0:
        return 0.0
    k = int(np.searchsorted(cumulative, fraction * total))
    return float(frequencies_hz[min(k, len(frequencies_hz) - 1)])


def selection_period(highest_frequency_hz: float, comm_period_s: float) -> float:
    """§V: 5 samples per period of the highest significant frequency, rounded down to a multiple of T_c [s]
    (at least T_c)."""
    if highest_frequency_hz <= 0.0:
        raise ValueError("no significant frequency: the operator did not move")
    ideal = 1.0 / (SAMPLES_PER_PERIOD * highest_frequency_hz)
    # a period that is a whole number of T_c within rounding error counts as that number
    periods = max(1, math.floor(ideal / comm_period_s + 1e-9))
    return round(periods * comm_period_s, 9)


__all__ = [
    "POWER_FRACTION",
    "SAMPLES_PER_PERIOD",
    "Spectrum",
    "highest_significant_frequency",
    "selection_period",
    "spectrum_of_velocity",
    "uniform_resample",
    "velocity_spectrum",
]
