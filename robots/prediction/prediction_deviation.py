"""§III-A learnt prediction deviations d_i (Cartesian) and d'_i (joint space), per horizon step i.

**Choice** (EQUATIONS.md §A): ``d_i`` is learnt from the errors of earlier predictions at the same horizon
step — a prediction made ``i`` steps ago vs. what actually happened at its time — with the configured
prior until ``min_error_samples`` errors exist at that step.

The statistic is the **RMS** of the errors per dimension, ``d_i = sqrt(mean(e²))``, over the last
``max_error_samples`` errors of step i (a sliding window, so the deviation follows a change of operator or
task). RMS, not mean ``|e|``: ``d_i`` is used as the standard deviation of the distribution Ω(p_i, d_i)
(Eqs. 5–8) and of the limit tightening (Eq. 2); for zero-mean Gaussian errors the RMS converges to σ,
whereas mean ``|e|`` converges to σ·√(2/π) ≈ 0.8σ and would understate the spread. A systematic lag (a
bias) also counts in the RMS, as it should: it is an error the predictor makes.

Matching by time: :meth:`PredictionDeviation.record` stores a prediction made at ``t0`` whose point i is at
``t0 + i·step_s``; :meth:`PredictionDeviation.observe` takes the actual values at their times and scores every
pending point that lies between two observed samples (interpolated between them: linearly for vectors,
by the geodesic for orientations), each point once. Points older than the observed window are dropped.

Two kinds:

- :class:`CartesianPredictionDeviation` (6 dims): values are ``(p (3,) [m], q (4,) wxyz)`` packed as (7,);
  the error is ``(p_actual − p_pred, log(q_pred⁻¹ ⊗ q_actual))`` — a rotation vector in the predicted
  object's own (body) frame, the same convention as the predictor's angular velocity.
- :class:`JointPredictionDeviation` (6 joints): values are joint vectors [rad]; the caller records the IK of
  the predicted points (NaN rows where no IK exists, which are never scored) and observes the measured (or
  IK) joints later; one instance per robot.

Step i = 0 is the current point: its error is zero by construction; its deviation is ``floor_std``.
"""

from __future__ import annotations

import bisect
import logging
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import PredictionConfig
from robots.geometry.se3 import quat_conjugate, quat_exp, quat_log, quat_multiply, quat_normalize

Array = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)


class DeviationInputError(ValueError):
    """Bad input to a deviation tracker (shape, non-finite values, time going backwards)."""


@dataclass
class _PendingPrediction:
    time_s: float
    """When the prediction was made (its point 0) [s]."""
    values: Array
    """(k+1, width) predicted values."""
    scored: npt.NDArray[np.bool_]
    """(k+1,) which points have been compared with the actual values (point 0 never is)."""


class PredictionDeviation:
    """Learns per-step deviations of a vector-valued prediction (error = actual − predicted)."""

    width: int = 0
    """Number of stored values per point (7 for Cartesian p+q, 6 for joints); set by the constructor."""

    def __init__(
        self,
        prior_std: npt.ArrayLike,
        *,
        horizon_steps: int,
        step_s: float,
        min_error_samples: int,
        max_error_samples: int = 200,
        floor_std: float = 0.0,
        max_gap_s: float | None = None,
        width: int | None = None,
    ) -> None:
        """
        Args:
            prior_std: (dims,) deviation used at a step until it has ``min_error_samples`` errors.
            horizon_steps: k; points i = 0..k.
            step_s: time between predicted points (T_s) [s].
            min_error_samples: errors needed at a step before they replace the prior.
            max_error_samples: sliding window of errors per step.
            floor_std: smallest deviation reported (also the value at i = 0).
            max_gap_s: two observed samples farther apart than this are not interpolated between
                (default 2·step_s) [s].
            width: values per point (default: dims).
        """
        prior = np.asarray(prior_std, dtype=np.float64).ravel()
        if prior.size == 0 or np.any(~np.isfinite(prior)) or np.any(prior < 0.0):
            raise DeviationInputError("prior_std must be a non-empty vector of finite values ≥ 0")
        if horizon_steps < 1 or step_s <= 0.0 or min_error_samples < 1 or max_error_samples < min_error_samples:
            raise DeviationInputError(
                "need horizon_steps ≥ 1, step_s > 0, 1 ≤ min_error_samples ≤ max_error_samples"
            )
        if floor_std < 0.0:
            raise DeviationInputError(f"floor_std must be ≥ 0, got {floor_std}")
        self.dims = prior.size
        self.width = self.dims if width is None else width
        self.horizon_steps = horizon_steps
        self.step_s = float(step_s)
        self.min_error_samples = min_error_samples
        self.floor_std = float(floor_std)
        self.max_gap_s = 2.0 * self.step_s if max_gap_s is None else float(max_gap_s)
        self._prior = prior
        self._errors: list[deque[Array]] = [deque(maxlen=max_error_samples) for _ in range(horizon_steps + 1)]
        # the same errors as rows, oldest first (std() reads them every cycle without rebuilding an array)
        self._error_rows = np.zeros((horizon_steps + 1, max_error_samples, self.dims))
        # only the last k+1 predictions (one per step) can still be scored; margin for faster callers
        self._pending: deque[_PendingPrediction] = deque(maxlen=8 * (horizon_steps + 1))

    # -- what subclasses specialise ------------------------------------------------------------------

    def _interpolate(self, v0: Array, v1: Array, s: float) -> Array:
        """Value at fraction s ∈ [0, 1] between two observed values (width,)."""
        return (1.0 - s) * v0 + s * v1

    def _error(self, predicted: Array, actual: Array) -> Array:
        """Error (dims,) of a predicted value (width,) against the actual one."""
        return actual - predicted

    def _errors_of(self, predicted: Array, actual: Array) -> Array:
        """Errors (m, dims) of m predicted values (m, width) against the actual ones (row by row)."""
        return np.stack([self._error(p, a) for p, a in zip(predicted, actual, strict=True)])

    # -- API -----------------------------------------------------------------------------------------

    def add_error(self, step: int, error: npt.ArrayLike) -> None:
        """Feed one observed error (dims,) at horizon step ``step`` (1..k) directly."""
        if not 1 <= step <= self.horizon_steps:
            raise DeviationInputError(f"step must be in 1..{self.horizon_steps}, got {step}")
        e = np.asarray(error, dtype=np.float64).ravel()
        if e.shape != (self.dims,) or not np.all(np.isfinite(e)):
            raise DeviationInputError(f"error must be ({self.dims},) finite, got {e.shape}")
        self._push_error(step, e)

    def _push_error(self, step: int, e: Array) -> None:
        """Append one error (dims,) at ``step`` (the window drops the oldest when full)."""
        errs = self._errors[step]
        rows = self._error_rows[step]
        if len(errs) == errs.maxlen:
            rows[:-1] = rows[1:]
            rows[-1] = e
        else:
            rows[len(errs)] = e
        errs.append(e)

    def record(self, time_s: float, predicted: npt.ArrayLike) -> None:
        """Store a prediction made at ``time_s`` [s]: (k+1, width), point i at ``time_s + i·step_s``.

        A prediction at the same time as the last one replaces it (the same cycle predicted twice).
        """
        v = np.array(predicted, dtype=np.float64)
        if v.shape != (self.horizon_steps + 1, self.width):
            raise DeviationInputError(f"predicted must be ({self.horizon_steps + 1}, {self.width}), got {v.shape}")
        t = float(time_s)
        if not np.isfinite(t):
            raise DeviationInputError("time_s must be finite")
        if self._pending:
            last = self._pending[-1].time_s
            if t < last - 1e-9:
                raise DeviationInputError(f"time went backwards: {t} < {last}")
            if abs(t - last) <= 1e-9:
                self._pending.pop()
        scored = np.zeros(self.horizon_steps + 1, dtype=bool)
        scored[0] = True
        scored |= np.any(~np.isfinite(v), axis=1)  # no value (e.g. no IK) → never scored
        self._pending.append(_PendingPrediction(t, v, scored))

    def observe(self, times_s: npt.ArrayLike, actual: npt.ArrayLike) -> int:
        """Score pending predictions against what actually happened.

        Args:
            times_s: (m,) increasing sample times [s].
            actual: (m, width) actual values at those times.

        Returns:
            How many errors were added.
        """
        t = np.asarray(times_s, dtype=np.float64).ravel()
        a = np.asarray(actual, dtype=np.float64)
        if a.shape != (t.size, self.width):
            raise DeviationInputError(f"actual must be ({t.size}, {self.width}), got {a.shape}")
        if t.size == 0:
            return 0
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
            raise DeviationInputError("times_s and actual must be finite")
        if np.any(np.diff(t) <= 0.0):
            raise DeviationInputError("times_s must be strictly increasing")
        added = 0
        tol = 1e-9
        hits: list[tuple[int, Array, Array]] = []  # (step, predicted, actual), scored in one batch below
        # plain Python floats and bisect for the few (≤ k+1 per prediction) scalar look-ups: the same numbers
        # as numpy scalars and searchsorted, without a numpy call per point (issue #3, the cycle's cost)
        tl = t.tolist()
        t_first, t_last, last = tl[0], tl[-1], len(tl) - 1
        for pred in self._pending:
            scored = pred.scored
            for i, done in enumerate(scored.tolist()):
                if done:
                    continue
                tp = pred.time_s + i * self.step_s
                if tp < t_first - tol or tp > t_last + tol:
                    continue
                j = min(bisect.bisect_left(tl, tp - tol), last)  # first sample at or after tp
                if abs(tl[j] - tp) <= tol:
                    value = a[j]
                else:
                    if tl[j] - tl[j - 1] > self.max_gap_s:
                        logger.debug("gap of %.3f s in the observed samples at %.3f s", tl[j] - tl[j - 1], tp)
                        scored[i] = True  # a gap in the data: this point cannot be scored
                        continue
                    s = (tp - tl[j - 1]) / (tl[j] - tl[j - 1])
                    value = self._interpolate(a[j - 1], a[j], s)
                hits.append((i, pred.values[i], value))
                scored[i] = True
                added += 1
        if hits:
            errors = self._errors_of(np.stack([h[1] for h in hits]), np.stack([h[2] for h in hits]))
            for (step, _, _), e in zip(hits, errors, strict=True):
                self._push_error(step, e)
        # drop predictions that are fully scored or whose unscored points are older than the window
        while self._pending:
            p = self._pending[0]
            unscored = [i for i, done in enumerate(p.scored.tolist()) if not done]
            if not unscored or p.time_s + unscored[-1] * self.step_s < t_first - tol:
                self._pending.popleft()
            else:
                break
        return added

    def update(
        self, times_s: npt.ArrayLike, actual: npt.ArrayLike, *, now_s: float, predicted: npt.ArrayLike
    ) -> int:
        """One cycle: :meth:`observe` the actual samples, then :meth:`record` the prediction made at now_s."""
        added = self.observe(times_s, actual)
        self.record(now_s, predicted)
        return added

    def error_counts(self) -> npt.NDArray[np.int64]:
        """(k+1,) errors held per step (0 at i = 0)."""
        return np.array([len(e) for e in self._errors], dtype=np.int64)

    def std(self) -> Array:
        """(k+1, dims) deviation d_i: RMS of the observed errors at step i, or the prior with too few.

        Row 0 (the current point) is ``floor_std``; every value is at least ``floor_std``.
        """
        counts = np.array([len(e) for e in self._errors], dtype=np.float64)  # (k+1,)
        # d_i = sqrt(mean(e²)) per dimension, every step at once: the rows past a step's count are zero (never
        # written, cleared by reset), so summing all of them adds exact zeros to the same sequential sum
        R = self._error_rows
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.sqrt(np.sum(R * R, axis=1) / counts[:, None])
        out = np.where((counts >= self.min_error_samples)[:, None], rms, self._prior)
        out[0] = self.floor_std
        return np.maximum(out, self.floor_std)

    def reset(self) -> None:
        """Forget every error and pending prediction (the prior applies again)."""
        for e in self._errors:
            e.clear()
        self._error_rows[:] = 0.0  # std() sums every row: the unused ones must stay zero
        self._pending.clear()


class CartesianPredictionDeviation(PredictionDeviation):
    """d_i of the object's pose: 3 position [m] + 3 orientation (body rotation vector) [rad].

    Values are packed ``(p (3,), q wxyz (4,))`` = (7,) per point.
    """

    def __init__(
        self,
        config: PredictionConfig,
        *,
        step_s: float,
        max_error_samples: int = 200,
        floor_std: float = 0.0,
    ) -> None:
        prior = np.r_[np.full(3, config.prior_position_std), np.full(3, config.prior_orientation_std)]
        super().__init__(
            prior,
            horizon_steps=config.horizon_steps,
            step_s=step_s,
            min_error_samples=config.min_error_samples,
            max_error_samples=max_error_samples,
            floor_std=floor_std,
            width=7,
        )

    def _interpolate(self, v0: Array, v1: Array, s: float) -> Array:
        p = (1.0 - s) * v0[:3] + s * v1[:3]
        # geodesic (SLERP) between the two orientations: q0 ⊗ exp(s·log(q0⁻¹ ⊗ q1))
        q0 = quat_normalize(v0[3:])
        q = quat_multiply(q0, quat_exp(s * quat_log(quat_multiply(quat_conjugate(q0), v1[3:]))))
        return np.r_[p, q]

    def _error(self, predicted: Array, actual: Array) -> Array:
        dp = actual[:3] - predicted[:3]
        # rotation from the predicted to the actual orientation, in the predicted (body) frame
        dr = quat_log(quat_multiply(quat_conjugate(quat_normalize(predicted[3:])), quat_normalize(actual[3:])))
        return np.r_[dp, dr]

    def _errors_of(self, predicted: Array, actual: Array) -> Array:
        # :meth:`_error` for m rows at once (the same arithmetic, row by row)
        dp = actual[:, :3] - predicted[:, :3]
        dr = quat_log(
            quat_multiply(quat_conjugate(quat_normalize(predicted[:, 3:])), quat_normalize(actual[:, 3:]))
        )
        return np.concatenate([dp, dr], axis=1)


class JointPredictionDeviation(PredictionDeviation):
    """d'_i of one robot's joints [rad] (6,), for the limit tightening of Eq. (2)."""

    def __init__(
        self,
        config: PredictionConfig,
        *,
        step_s: float,
        n_joints: int = 6,
        max_error_samples: int = 200,
        floor_std: float = 0.0,
    ) -> None:
        super().__init__(
            np.full(n_joints, config.prior_joint_std),
            horizon_steps=config.horizon_steps,
            step_s=step_s,
            min_error_samples=config.min_error_samples,
            max_error_samples=max_error_samples,
            floor_std=floor_std,
        )
