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

**Floor** (issue 11, item 9): at i ≥ 1 a learnt deviation never falls below ``deviation_floor_fraction`` of
its prior (``PredictionConfig``, default 0.5). Without it a still operator drives every error, hence every
d_i, to exactly 0 within ``min_error_samples`` cycles: Ω collapses onto its mean, the step from a pose to
the same pose has no direction and Eq. (4) scores it with σ_min, so Φ fell 0.154 → 0.067 in five cycles at
a fixed pose and jumped back to 0.171 when the operator moved again (a spurious dReval/dt of −0.07 then
+0.09 per second). Standing still for a second says little about how the next second's motion may
deviate; the prior (what an operator's motion deviates by) stays the scale of that uncertainty.

The bookkeeping is compiled (robots.compiled: every cycle scores ~k points of ~k pending predictions, a few
numbers each): pending predictions live in a ring of arrays, :func:`_observe_kernel` matches, interpolates,
scores and stores the errors, :func:`_std_kernel` takes the RMS. The formulas are the ones above (for the
Cartesian kind se3's quat_log / quat_exp / quat_multiply / quat_normalize, element by element);
tests/robots/prediction/test_deviation_kernels.py compares them with those numpy functions.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import numpy.typing as npt

from config.schema import PredictionConfig
from robots.compiled import kernel, register_warm_up
from robots.geometry.se3_compiled import quat_unit
from robots.kernel_arrays import as_kernel_array

Array = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)


class DeviationInputError(ValueError):
    """Bad input to a deviation tracker (shape, non-finite values, time going backwards)."""


_VECTOR = 0
"""Values compared as vectors: linear interpolation, error = actual − predicted."""
_POSE = 1
"""Values ``(p (3,), q wxyz (4,))``: geodesic interpolation, orientation error a body rotation vector."""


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
        prior_floor_fraction: float = 0.0,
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
            prior_floor_fraction: at i ≥ 1 no deviation falls below this fraction of its prior, in [0, 1]
                (``PredictionConfig.deviation_floor_fraction``: see its docstring).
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
        if not 0.0 <= prior_floor_fraction <= 1.0:
            raise DeviationInputError(f"prior_floor_fraction must be in [0, 1], got {prior_floor_fraction}")
        self.dims = prior.size
        self.width = self.dims if width is None else width
        self.horizon_steps = horizon_steps
        self.step_s = float(step_s)
        self.min_error_samples = min_error_samples
        self.floor_std = float(floor_std)
        self.max_gap_s = 2.0 * self.step_s if max_gap_s is None else float(max_gap_s)
        self._prior = prior
        self._floor = np.maximum(self.floor_std, prior_floor_fraction * prior)
        """(dims,) the least deviation at i ≥ 1: floor_std, or the fraction of the prior when larger."""
        K = horizon_steps + 1
        # the last max_error_samples errors of each step as rows, oldest first, and how many each step holds
        # (std() sums every row: the rows past a step's count stay zero)
        self._error_rows = np.zeros((K, max_error_samples, self.dims))
        self._counts = np.zeros(K, dtype=np.int64)
        # pending predictions, a ring of the last P (only the last k+1, one per step, can still be scored;
        # margin for faster callers): slot (head + j) % P holds the j-th oldest of ``_pending_count``
        P = 8 * K
        self._pend_t = np.zeros(P)
        self._pend_v = np.zeros((P, K, self.width))
        self._pend_scored = np.ones((P, K), dtype=np.bool_)
        self._ring = np.zeros(2, dtype=np.int64)  # (head, count)

    _kind: int = _VECTOR
    """How values are interpolated and compared (:data:`_VECTOR`, :data:`_POSE`): set by a subclass."""

    # -- API -----------------------------------------------------------------------------------------

    def add_error(self, step: int, error: npt.ArrayLike) -> None:
        """Feed one observed error (dims,) at horizon step ``step`` (1..k) directly."""
        if not 1 <= step <= self.horizon_steps:
            raise DeviationInputError(f"step must be in 1..{self.horizon_steps}, got {step}")
        e = np.asarray(error, dtype=np.float64).ravel()
        if e.shape != (self.dims,) or not np.all(np.isfinite(e)):
            raise DeviationInputError(f"error must be ({self.dims},) finite, got {e.shape}")
        _push_error(self._error_rows, self._counts, step, e)

    def record(self, time_s: float, predicted: npt.ArrayLike) -> None:
        """Store a prediction made at ``time_s`` [s]: (k+1, width), point i at ``time_s + i·step_s``.

        A prediction at the same time as the last one replaces it (the same cycle predicted twice).
        """
        v = np.asarray(predicted, dtype=np.float64)
        if v.shape != (self.horizon_steps + 1, self.width):
            raise DeviationInputError(f"predicted must be ({self.horizon_steps + 1}, {self.width}), got {v.shape}")
        t = float(time_s)
        if not math.isfinite(t):
            raise DeviationInputError("time_s must be finite")
        head, count = int(self._ring[0]), int(self._ring[1])
        P = self._pend_t.size
        if count:
            last = float(self._pend_t[(head + count - 1) % P])
            if t < last - 1e-9:
                raise DeviationInputError(f"time went backwards: {t} < {last}")
            if abs(t - last) <= 1e-9:
                count -= 1  # replaced
        if count == P:  # full: the oldest is dropped
            head, count = (head + 1) % P, count - 1
        slot = (head + count) % P
        self._pend_t[slot] = t
        self._pend_v[slot] = v
        # point 0 is never scored, nor a point without a value (e.g. no IK)
        _unscorable(self._pend_v[slot], self._pend_scored[slot])
        self._ring[0], self._ring[1] = head, count + 1

    def observe(self, times_s: npt.ArrayLike, actual: npt.ArrayLike) -> int:
        """Score pending predictions against what actually happened.

        Args:
            times_s: (m,) increasing sample times [s].
            actual: (m, width) actual values at those times.

        Returns:
            How many errors were added.
        """
        t = as_kernel_array(np.asarray(times_s, dtype=np.float64).ravel())
        a = as_kernel_array(actual)
        if a.shape != (t.size, self.width):
            raise DeviationInputError(f"actual must be ({t.size}, {self.width}), got {a.shape}")
        if t.size == 0:
            return 0
        problem = _check_samples(t, a)
        if problem == 1:
            raise DeviationInputError("times_s and actual must be finite")
        if problem == 2:
            raise DeviationInputError("times_s must be strictly increasing")
        added, gaps = _observe_kernel(
            t,
            a,
            self._pend_t,
            self._pend_v,
            self._pend_scored,
            self._ring,
            self.step_s,
            self.max_gap_s,
            self._kind,
            self._error_rows,
            self._counts,
        )
        if gaps:
            logger.debug("%d predicted points fell in gaps of the observed samples (not scored)", gaps)
        return int(added)

    def update(
        self, times_s: npt.ArrayLike, actual: npt.ArrayLike, *, now_s: float, predicted: npt.ArrayLike
    ) -> int:
        """One cycle: :meth:`observe` the actual samples, then :meth:`record` the prediction made at now_s."""
        added = self.observe(times_s, actual)
        self.record(now_s, predicted)
        return added

    def error_counts(self) -> npt.NDArray[np.int64]:
        """(k+1,) errors held per step (0 at i = 0)."""
        return self._counts.copy()

    def std(self) -> Array:
        """(k+1, dims) deviation d_i: RMS of the observed errors at step i, or the prior with too few.

        Row 0 (the current point) is ``floor_std``; every other value is at least ``floor_std`` and
        ``prior_floor_fraction`` × its prior.
        """
        return _std_kernel(
            self._error_rows, self._counts, self._prior, self.min_error_samples, self.floor_std, self._floor
        )

    def reset(self) -> None:
        """Forget every error and pending prediction (the prior applies again)."""
        self._error_rows[:] = 0.0  # std() sums every row: the unused ones must stay zero
        self._counts[:] = 0
        self._ring[:] = 0


class CartesianPredictionDeviation(PredictionDeviation):
    """d_i of the object's pose: 3 position [m] + 3 orientation (body rotation vector) [rad].

    Values are packed ``(p (3,), q wxyz (4,))`` = (7,) per point; between two observed samples the position
    is interpolated linearly and the orientation along the geodesic, ``q0 ⊗ exp(s·log(q0⁻¹ ⊗ q1))``; the error
    is ``(p_actual − p_pred, log(q_pred⁻¹ ⊗ q_actual))``, the rotation in the predicted (body) frame.
    """

    _kind = _POSE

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
            prior_floor_fraction=config.deviation_floor_fraction,
            width=7,
        )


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
            prior_floor_fraction=config.deviation_floor_fraction,
        )


# -- compiled kernels (robots.compiled) ------------------------------------------------------------------

_TOL_S = 1e-9
"""Two times closer than this are the same sample [s]."""


@kernel
def _push_error(rows: Array, counts: npt.NDArray[np.int64], step: int, e: Array) -> None:
    """Append one error (dims,) at ``step``: rows (K, max, dims) oldest first, the oldest dropped when full."""
    n_max = rows.shape[1]
    if counts[step] == n_max:
        for r in range(n_max - 1):
            for j in range(rows.shape[2]):
                rows[step, r, j] = rows[step, r + 1, j]
        for j in range(rows.shape[2]):
            rows[step, n_max - 1, j] = e[j]
    else:
        for j in range(rows.shape[2]):
            rows[step, counts[step], j] = e[j]
        counts[step] += 1


@kernel
def _unscorable(v: Array, scored: npt.NDArray[np.bool_]) -> None:
    """``scored`` (K,) of a new prediction v (K, width): point 0 and every point with a non-finite value."""
    for i in range(v.shape[0]):
        done = i == 0
        for j in range(v.shape[1]):
            if not math.isfinite(v[i, j]):
                done = True
        scored[i] = done


@kernel
def _check_samples(t: Array, a: Array) -> int:
    """0, or 1 (a non-finite value) or 2 (times not strictly increasing), checked in that order."""
    for i in range(t.shape[0]):
        if not math.isfinite(t[i]):
            return 1
        for j in range(a.shape[1]):
            if not math.isfinite(a[i, j]):
                return 1
    for i in range(t.shape[0] - 1):
        if not t[i + 1] - t[i] > 0.0:
            return 2
    return 0


@kernel
def _conj_times(
    a: tuple[float, float, float, float], b: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    """a⁻¹ ⊗ b (a unit): se3's quat_multiply(quat_conjugate(a), b)."""
    aw, ax, ay, az = a[0], -a[1], -a[2], -a[3]
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@kernel
def _log(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """se3's quat_log: the rotation vector of q (normalised, short arc) [rad]."""
    w, x, y, z = quat_unit(q[0], q[1], q[2], q[3])
    w = min(max(w, -1.0), 1.0)
    s = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(s, w)
    scale = angle / max(s, 1e-12) if s > 1e-9 else 2.0
    return x * scale, y * scale, z * scale


@kernel
def _observe_kernel(
    t: Array,
    a: Array,
    pend_t: Array,
    pend_v: Array,
    pend_scored: npt.NDArray[np.bool_],
    ring: npt.NDArray[np.int64],
    step_s: float,
    max_gap_s: float,
    kind: int,
    rows: Array,
    counts: npt.NDArray[np.int64],
) -> tuple[int, int]:
    """:meth:`PredictionDeviation.observe` on validated samples t (m,), a (m, width): (errors added, points
    dropped in gaps). Oldest prediction first, each point once; then the fully scored or outdated predictions
    at the ring's head are dropped."""
    tol = _TOL_S
    m = t.shape[0]
    t_first, t_last = t[0], t[m - 1]
    P = pend_t.shape[0]
    K = pend_v.shape[1]
    W = pend_v.shape[2]
    head, count = ring[0], ring[1]
    added = 0
    gaps = 0
    value = np.empty(W)
    e = np.empty(rows.shape[2])
    for c in range(count):
        slot = (head + c) % P
        for i in range(K):
            if pend_scored[slot, i]:
                continue
            tp = pend_t[slot] + i * step_s
            if tp < t_first - tol or tp > t_last + tol:
                continue
            j = min(np.searchsorted(t, tp - tol), m - 1)  # first sample at or after tp (bisect_left)
            if abs(t[j] - tp) <= tol:
                for w in range(W):
                    value[w] = a[j, w]
            else:
                if t[j] - t[j - 1] > max_gap_s:
                    pend_scored[slot, i] = True  # a gap in the data: this point cannot be scored
                    gaps += 1
                    continue
                s = (tp - t[j - 1]) / (t[j] - t[j - 1])
                if kind == _VECTOR:
                    for w in range(W):
                        value[w] = (1.0 - s) * a[j - 1, w] + s * a[j, w]
                else:
                    for w in range(3):
                        value[w] = (1.0 - s) * a[j - 1, w] + s * a[j, w]
                    # geodesic: q0 ⊗ exp(s·log(q0⁻¹ ⊗ q1)), q0 normalised
                    q0 = quat_unit(a[j - 1, 3], a[j - 1, 4], a[j - 1, 5], a[j - 1, 6])
                    rx, ry, rz = _log(_conj_times(q0, (a[j, 3], a[j, 4], a[j, 5], a[j, 6])))
                    rx, ry, rz = s * rx, s * ry, s * rz
                    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
                    half = 0.5 * angle
                    f = math.sin(half) / max(angle, 1e-12) if angle > 1e-9 else 0.5 - angle**2 / 48.0
                    bw, bx, by, bz = math.cos(half), rx * f, ry * f, rz * f
                    aw, ax, ay, az = q0
                    value[3] = aw * bw - ax * bx - ay * by - az * bz
                    value[4] = aw * bx + ax * bw + ay * bz - az * by
                    value[5] = aw * by - ax * bz + ay * bw + az * bx
                    value[6] = aw * bz + ax * by - ay * bx + az * bw
            if kind == _VECTOR:
                for w in range(W):
                    e[w] = value[w] - pend_v[slot, i, w]
            else:
                for w in range(3):
                    e[w] = value[w] - pend_v[slot, i, w]
                qp = quat_unit(pend_v[slot, i, 3], pend_v[slot, i, 4], pend_v[slot, i, 5], pend_v[slot, i, 6])
                qa = quat_unit(value[3], value[4], value[5], value[6])
                e[3], e[4], e[5] = _log(_conj_times(qp, qa))  # predicted → actual, body frame
            _push_error(rows, counts, i, e)
            pend_scored[slot, i] = True
            added += 1
    # drop predictions that are fully scored or whose unscored points are older than the window
    while count > 0:
        last_unscored = -1
        for i in range(K):
            if not pend_scored[head, i]:
                last_unscored = i
        if last_unscored < 0 or pend_t[head] + last_unscored * step_s < t_first - tol:
            head = (head + 1) % P
            count -= 1
        else:
            break
    ring[0], ring[1] = head, count
    return added, gaps


@kernel
def _std_kernel(
    rows: Array, counts: npt.NDArray[np.int64], prior: Array, min_samples: int, floor: float, least: Array
) -> Array:
    """(K, dims) d_i = sqrt(mean(e²)) per dimension (the rows in order), the prior below ``min_samples``
    errors, ``floor`` at i = 0, at least ``least`` (dims,) at i ≥ 1."""
    K, n_max, D = rows.shape
    out = np.empty((K, D))
    for i in range(K):
        for j in range(D):
            if i == 0:
                out[i, j] = floor
                continue
            if counts[i] >= min_samples:
                sq = 0.0
                for r in range(n_max):
                    sq += rows[i, r, j] * rows[i, r, j]
                d = math.sqrt(sq / counts[i])
            else:
                d = prior[j]
            out[i, j] = max(d, least[j])
    return out


def _warm_up() -> None:
    cfg = PredictionConfig()
    for dev in (CartesianPredictionDeviation(cfg, step_s=0.144), JointPredictionDeviation(cfg, step_s=0.144)):
        K, W = cfg.horizon_steps + 1, dev.width
        values = np.zeros((K, W))
        if W == 7:
            values[:, 3] = 1.0
        dev.record(0.0, values)
        t = np.array([0.0, 0.1, 0.2])  # 0.144 between two samples: interpolated
        dev.observe(t, np.broadcast_to(values[0], (3, W)))
        dev.add_error(1, np.zeros(dev.dims))
        dev.std()


register_warm_up(_warm_up)
