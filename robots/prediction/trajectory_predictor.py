"""§III-A trajectory prediction: where the operator will drive the object in the next k selection periods.

Input: the operator's recent object trajectory (:class:`OperatorTrajectory`, oldest first, constant rate).
The service samples the operator at the selection period T_s (one sample per cycle); faster sampling also
works for the fit, but see the acceleration estimate below. Output: :class:`PredictedTrajectory` with k+1
points, i = 0 the latest sample (the current point, at the latest sample's time), i = 1..k at
``τ = i·T_s`` after it.

Positions (EQUATIONS.md §A): per coordinate, least squares ``p(τ) = c0 + c1·τ + c2·τ²`` over the last n
samples, τ measured from the latest sample (so the fitted samples have τ ≤ 0), evaluated at τ = i·T_s.

Window n: ``n = clamp(round(c_n / (mean‖a‖ + ε)), n_min, n_max)`` with ``c_n = window_gain`` [m/s²]. The
acceleration a is estimated by second differences at the sample rate,
``a_j = (p_{j+1} − 2·p_j + p_{j−1}) / Δt²`` (Δt the median sample interval), over the last
``accel_samples`` samples (default 8, about 1 s at T_s: recent enough to react to a turn, long enough not to
follow single noisy samples). Second differences amplify position noise by ~√6/Δt²; at faster sampling
than T_s the noise dominates and n tends to n_min — sample at T_s, as the service does. Fewer samples than
n: all are used.

Orientations: first-order (constant angular velocity) extrapolation from the last two orientations,
``q(τ) = q_now ⊗ exp(τ·ω)``, ``ω = log(q_prev⁻¹ ⊗ q_now) / Δt``, short arc. With this product order ω is
the angular velocity in the object's own (body) frame; the deviation tracker measures orientation errors
in the same (predicted body) frame.

Fewer than 3 samples: 1 sample → constant pose; 2 samples → linear extrapolation of the position
(``p_now + τ·(p_now − p_prev)/Δt``) and the same constant-ω orientation; acceleration 0.

``acceleration``: the magnitude of the fitted second-order term, ``‖2·c2‖`` [m/s²] (0 below 3 samples).
``std``: the learnt deviations of :class:`CartesianPredictionDeviation` (fed by every :meth:`predict` call
with ``learn=True``: the new samples score the earlier predictions, then this prediction is recorded).
"""

from __future__ import annotations

import logging

import numpy as np
import numpy.typing as npt

from config.schema import PredictionConfig
from robots.geometry.se3 import quat_conjugate, quat_exp, quat_log, quat_multiply, quat_normalize
from robots.prediction.prediction_deviation import CartesianPredictionDeviation
from robots.selection.selection_result import OperatorTrajectory, PredictedTrajectory

Array = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)


class TrajectoryInputError(ValueError):
    """The operator trajectory is malformed (shape, non-finite, times not increasing); nothing was learnt."""


class TrajectoryPredictor:
    """§III-A predictor with learnt per-step deviations; one per service (the operator's object)."""

    def __init__(
        self,
        config: PredictionConfig,
        *,
        selection_period_s: float,
        deviation: CartesianPredictionDeviation | None = None,
        accel_samples: int = 8,
        epsilon: float = 1e-3,
    ) -> None:
        """
        Args:
            config: k, n_min, n_max, c_n, priors.
            selection_period_s: T_s, spacing of the predicted points [s].
            deviation: the Cartesian deviation tracker (default: a new one from ``config``).
            accel_samples: samples (≥ 3) over which mean‖a‖ is estimated for the window choice.
            epsilon: ε in the window formula [m/s²].
        """
        if selection_period_s <= 0.0:
            raise TrajectoryInputError(f"selection_period_s must be > 0, got {selection_period_s}")
        if accel_samples < 3:
            raise TrajectoryInputError(f"accel_samples must be ≥ 3, got {accel_samples}")
        if epsilon <= 0.0:
            raise TrajectoryInputError(f"epsilon must be > 0, got {epsilon}")
        self.config = config
        self.T_s = float(selection_period_s)
        self.accel_samples = accel_samples
        self.epsilon = float(epsilon)
        self.deviation = deviation or CartesianPredictionDeviation(config, step_s=self.T_s)
        if self.deviation.horizon_steps != config.horizon_steps:
            raise TrajectoryInputError("deviation tracker and config disagree on the horizon k")

    # ------------------------------------------------------------------------------------------------

    @staticmethod
    def _validate(trajectory: OperatorTrajectory) -> tuple[Array, Array, Array]:
        t = np.asarray(trajectory.times_s, dtype=np.float64).ravel()
        p = np.asarray(trajectory.positions, dtype=np.float64)
        q = np.asarray(trajectory.orientations_wxyz, dtype=np.float64)
        n = t.size
        if n == 0:
            raise TrajectoryInputError("the operator trajectory is empty")
        if p.shape != (n, 3) or q.shape != (n, 4):
            raise TrajectoryInputError(
                f"expected times (n,), positions (n, 3), orientations (n, 4); got {t.shape}, {p.shape}, {q.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            raise TrajectoryInputError("the operator trajectory has non-finite values")
        if np.any(np.diff(t) <= 0.0):
            raise TrajectoryInputError("trajectory times must be strictly increasing")
        norms = np.linalg.norm(q, axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-3):
            raise TrajectoryInputError("orientations must be unit quaternions (w, x, y, z)")
        return t, p, q / norms[:, None]

    def window_size(self, times_s: npt.ArrayLike, positions: npt.ArrayLike) -> int:
        """n = clamp(round(c_n / (mean‖a‖ + ε)), n_min, n_max) from second differences (module docstring).

        Args:
            times_s: (m,) sample times [s], m ≥ 3.
            positions: (m, 3) [m].
        """
        t_all = np.asarray(times_s, dtype=np.float64)
        p_all = np.asarray(positions, dtype=np.float64)
        if t_all.size < 3 or p_all.shape != (t_all.size, 3):
            raise TrajectoryInputError("window_size needs times (m,) and positions (m, 3) with m ≥ 3")
        m = min(self.accel_samples, t_all.size)
        t, p = t_all[-m:], p_all[-m:]
        gaps = sorted((t[1:] - t[:-1]).tolist())  # the median sample spacing (np.median's value, no numpy call)
        half = len(gaps) // 2
        dt = gaps[half] if len(gaps) % 2 else (gaps[half - 1] + gaps[half]) / 2.0
        a = (p[2:] - 2.0 * p[1:-1] + p[:-2]) / dt**2  # (m−2, 3) second differences [m/s²]
        mean_a = float(np.mean(np.linalg.norm(a, axis=1)))
        n = round(self.config.window_gain / (mean_a + self.epsilon))
        return int(min(max(n, self.config.window_min), self.config.window_max))

    def _positions(self, t: Array, p: Array, tau: Array) -> tuple[Array, float, int]:
        """Predicted positions (k+1, 3) at τ (k+1,), acceleration ‖2·c2‖, samples used."""
        n_avail = t.size
        out = np.empty((tau.size, 3))
        if n_avail == 1:
            out[:] = p[-1]  # one sample: constant position
            return out, 0.0, 1
        if n_avail == 2:
            v = (p[-1] - p[-2]) / (t[-1] - t[-2])  # two samples: linear extrapolation
            out[:] = p[-1] + tau[:, None] * v
            return out, 0.0, 2
        n = min(self.window_size(t, p), n_avail)
        tau_fit = t[-n:] - t[-1]  # (n,) ≤ 0, τ from the latest sample [s]
        V = np.stack([np.ones(n), tau_fit, tau_fit**2], axis=1)  # (n, 3) Vandermonde
        c, *_ = np.linalg.lstsq(V, p[-n:], rcond=None)  # (3 coeffs, 3 coords): p(τ) = c0 + c1·τ + c2·τ²
        out = c[0] + tau[:, None] * c[1] + tau[:, None] ** 2 * c[2]
        out[0] = p[-1]  # i = 0 is the current point itself
        return out, float(np.linalg.norm(2.0 * c[2])), n

    @staticmethod
    def _orientations(t: Array, q: Array, tau: Array) -> Array:
        """Predicted orientations (k+1, 4): q(τ) = q_now ⊗ exp(τ·ω), ω body-frame from the last two."""
        q_now = q[-1]
        if t.size == 1:
            return np.tile(quat_normalize(q_now), (tau.size, 1))
        # ω = log(q_prev⁻¹ ⊗ q_now) / Δt, short arc (quat_log takes w ≥ 0) [rad/s], body frame
        omega = quat_log(quat_multiply(quat_conjugate(q[-2]), q_now)) / (t[-1] - t[-2])
        out = quat_normalize(quat_multiply(q_now, quat_exp(tau[:, None] * omega)))
        out[0] = quat_normalize(q_now)
        return out

    def predict(self, trajectory: OperatorTrajectory, *, learn: bool = True) -> PredictedTrajectory:
        """Predict the next k points from the operator's recent trajectory.

        Args:
            trajectory: the recent samples (n ≥ 1), oldest first.
            learn: score earlier predictions against these samples and record this one (the deviations
                ``std`` are learnt from that); False predicts without touching the tracker.

        Returns:
            k+1 points at ``t_latest + i·T_s``, with the learnt ``std`` (k+1, 6).
        """
        t, p, q = self._validate(trajectory)
        k = self.config.horizon_steps
        tau = np.arange(k + 1, dtype=np.float64) * self.T_s  # τ = 0, T_s, …, k·T_s
        positions, acceleration, n = self._positions(t, p, tau)
        orientations = self._orientations(t, q, tau)
        if learn:
            self.deviation.observe(t, np.concatenate([p, q], axis=1))
            self.deviation.record(float(t[-1]), np.concatenate([positions, orientations], axis=1))
        return PredictedTrajectory(
            times_s=t[-1] + tau,
            positions=positions,
            orientations_wxyz=orientations,
            std=self.deviation.std(),
            acceleration=acceleration,
            window=n,
        )
