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

The arithmetic is compiled (robots.compiled: a cycle's prediction is a few dozen numbers, numpy's per-call
overhead was most of its cost): :func:`_check_trajectory` (the input checks and the normalised
quaternions), :func:`_window_kernel` and :func:`_predict_kernel`. The least-squares fit is a Householder
QR of the (n, 3) Vandermonde matrix (backward stable, like numpy's ``lstsq``; the predicted points agree with
it to ~1e-14 m, tests/robots/prediction/test_predictor_kernels.py compares them); the quaternion formulas
are se3's (``quat_log``, ``quat_exp``, ``quat_multiply``, ``quat_normalize``), element by element.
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
        t, p = as_kernel_array(t), as_kernel_array(p)
        problem, q_unit = _check_trajectory(t, p, as_kernel_array(q))
        if problem:
            raise TrajectoryInputError(_PROBLEMS[problem])
        return t, p, q_unit

    def window_size(self, times_s: npt.ArrayLike, positions: npt.ArrayLike) -> int:
        """n = clamp(round(c_n / (mean‖a‖ + ε)), n_min, n_max) from second differences (module docstring).

        Args:
            times_s: (m,) sample times [s], m ≥ 3.
            positions: (m, 3) [m].
        """
        t_all = as_kernel_array(times_s)
        p_all = as_kernel_array(positions)
        if t_all.size < 3 or p_all.shape != (t_all.size, 3):
            raise TrajectoryInputError("window_size needs times (m,) and positions (m, 3) with m ≥ 3")
        c = self.config
        return int(
            _window_kernel(
                t_all.ravel(), p_all, self.accel_samples, c.window_gain, self.epsilon, c.window_min, c.window_max
            )
        )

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
        c = self.config
        tau = np.arange(c.horizon_steps + 1, dtype=np.float64) * self.T_s  # τ = 0, T_s, …, k·T_s
        positions, orientations, acceleration, n = _predict_kernel(
            t, p, q, tau, self.accel_samples, c.window_gain, self.epsilon, c.window_min, c.window_max
        )
        if learn:
            self.deviation.observe(t, np.concatenate([p, q], axis=1))
            self.deviation.record(float(t[-1]), np.concatenate([positions, orientations], axis=1))
        return PredictedTrajectory(
            times_s=t[-1] + tau,
            positions=positions,
            orientations_wxyz=orientations,
            std=self.deviation.std(),
            acceleration=float(acceleration),
            window=int(n),
        )


_PROBLEMS = {
    1: "the operator trajectory has non-finite values",
    2: "trajectory times must be strictly increasing",
    3: "orientations must be unit quaternions (w, x, y, z)",
}
"""The messages of :func:`_check_trajectory`'s codes."""


@kernel
def _check_trajectory(t: Array, p: Array, q: Array) -> tuple[int, Array]:
    """(problem, q / ‖q‖ (n, 4)): problem 0 for a valid trajectory, else the first failed check of
    :data:`_PROBLEMS` (non-finite values, times not strictly increasing, a quaternion off unit by > 1e-3)."""
    n = t.shape[0]
    out = np.empty((n, 4))
    for i in range(n):
        if not math.isfinite(t[i]):
            return 1, out
        for j in range(3):
            if not math.isfinite(p[i, j]):
                return 1, out
        for j in range(4):
            if not math.isfinite(q[i, j]):
                return 1, out
    for i in range(n - 1):
        if not t[i + 1] - t[i] > 0.0:
            return 2, out
    for i in range(n):
        norm = math.sqrt(q[i, 0] * q[i, 0] + q[i, 1] * q[i, 1] + q[i, 2] * q[i, 2] + q[i, 3] * q[i, 3])
        if abs(norm - 1.0) > 1e-3:
            return 3, out
        for j in range(4):
            out[i, j] = q[i, j] / norm
    return 0, out


@kernel
def _round_half_even(x: float) -> int:
    """Python's ``round(x)`` of a finite float ≥ 0 (ties to even)."""
    f = math.floor(x)
    r = x - f  # exact
    n = int(f)
    if r > 0.5 or (r == 0.5 and n % 2 == 1):
        n += 1
    return n


@kernel
def _window_kernel(
    t_all: Array, p_all: Array, accel_samples: int, gain: float, eps: float, n_min: int, n_max: int
) -> int:
    """:meth:`TrajectoryPredictor.window_size` of m ≥ 3 samples t (m,), p (m, 3): the median spacing Δt of
    the last ``accel_samples``, their second differences a_j, n = clamp(round(gain / (mean‖a‖ + ε)))."""
    m = min(accel_samples, t_all.shape[0])
    t = t_all[t_all.shape[0] - m :]
    p = p_all[p_all.shape[0] - m :]
    gaps = np.sort(t[1:] - t[:-1])
    half = gaps.shape[0] // 2
    dt = gaps[half] if gaps.shape[0] % 2 else (gaps[half - 1] + gaps[half]) / 2.0
    total = 0.0
    for j in range(1, m - 1):
        sq = 0.0
        for c in range(3):
            a = (p[j + 1, c] - 2.0 * p[j, c] + p[j - 1, c]) / dt**2  # second difference [m/s²]
            sq += a * a
        total += math.sqrt(sq)
    mean_a = total / (m - 2)
    n = _round_half_even(gain / (mean_a + eps))
    return min(max(n, n_min), n_max)


@kernel
def _fit_quadratic(tau: Array, P: Array) -> Array:
    """Least squares ``P ≈ c0 + c1·τ + c2·τ²`` per column: τ (n,), P (n, 3) → C (3 coeffs, 3 coords).

    Householder QR of the Vandermonde matrix [1, τ, τ²] (n ≥ 3 distinct τ: full rank), then back
    substitution."""
    n = tau.shape[0]
    A = np.empty((n, 3))
    B = P.copy()
    for i in range(n):
        A[i, 0] = 1.0
        A[i, 1] = tau[i]
        A[i, 2] = tau[i] * tau[i]
    v = np.empty(n)
    for j in range(3):
        s = 0.0
        for i in range(j, n):
            s += A[i, j] * A[i, j]
        alpha = -math.sqrt(s) if A[j, j] >= 0.0 else math.sqrt(s)  # reflect column j onto alpha·e_j
        vv = 0.0
        for i in range(j, n):
            v[i] = A[i, j]
        v[j] -= alpha
        for i in range(j, n):
            vv += v[i] * v[i]
        if vv == 0.0:
            continue
        _reflect(A, v, vv, j, j)  # (I − 2·v·vᵀ/vᵀv) applied to A's columns j.. and to every column of B
        _reflect(B, v, vv, j, 0)
    C = np.empty((3, 3))
    for c in range(3):
        for j in range(2, -1, -1):
            s = B[j, c]
            for col in range(j + 1, 3):
                s -= A[j, col] * C[col, c]
            C[j, c] = s / A[j, j]
    return C


@kernel
def _reflect(M: Array, v: Array, vv: float, j: int, first_column: int) -> None:
    """M[j:, c] −= (2·v·M[j:, c] / vv)·v for the columns c ≥ first_column (a Householder reflection)."""
    for c in range(first_column, M.shape[1]):
        d = 0.0
        for i in range(j, M.shape[0]):
            d += v[i] * M[i, c]
        f = 2.0 * d / vv
        for i in range(j, M.shape[0]):
            M[i, c] -= f * v[i]


@kernel
def _predict_kernel(
    t: Array,
    p: Array,
    q: Array,
    tau: Array,
    accel_samples: int,
    gain: float,
    eps: float,
    n_min: int,
    n_max: int,
) -> tuple[Array, Array, float, int]:
    """§III-A for m ≥ 1 valid samples t (m,), p (m, 3), unit q (m, 4) at τ (k+1,): predicted positions
    (k+1, 3), orientations (k+1, 4), acceleration ‖2·c2‖ [m/s²], samples used (see the module docstring)."""
    m = t.shape[0]
    K = tau.shape[0]
    pos = np.empty((K, 3))
    acceleration = 0.0
    used = m
    if m == 1:  # one sample: constant position
        for i in range(K):
            for c in range(3):
                pos[i, c] = p[0, c]
    elif m == 2:  # two samples: linear extrapolation
        for c in range(3):
            vel = (p[1, c] - p[0, c]) / (t[1] - t[0])
            for i in range(K):
                pos[i, c] = p[1, c] + tau[i] * vel
    else:
        used = min(_window_kernel(t, p, accel_samples, gain, eps, n_min, n_max), m)
        tau_fit = t[m - used :] - t[m - 1]  # (n,) ≤ 0, τ from the latest sample [s]
        C = _fit_quadratic(tau_fit, p[m - used :])  # p(τ) = c0 + c1·τ + c2·τ²
        for i in range(K):
            for c in range(3):
                pos[i, c] = C[0, c] + tau[i] * C[1, c] + tau[i] ** 2 * C[2, c]
        for c in range(3):
            pos[0, c] = p[m - 1, c]  # i = 0 is the current point itself
        acceleration = math.sqrt((2.0 * C[2, 0]) ** 2 + (2.0 * C[2, 1]) ** 2 + (2.0 * C[2, 2]) ** 2)
    # orientations: q(τ) = q_now ⊗ exp(τ·ω), ω = log(q_prev⁻¹ ⊗ q_now) / Δt (body frame, short arc)
    quats = np.empty((K, 4))
    nw, nx, ny, nz = quat_unit(q[m - 1, 0], q[m - 1, 1], q[m - 1, 2], q[m - 1, 3])
    if m == 1:
        for i in range(K):
            quats[i, 0], quats[i, 1], quats[i, 2], quats[i, 3] = nw, nx, ny, nz
        return pos, quats, acceleration, used
    aw, ax, ay, az = q[m - 2, 0], -q[m - 2, 1], -q[m - 2, 2], -q[m - 2, 3]  # q_prev⁻¹
    bw, bx, by, bz = q[m - 1, 0], q[m - 1, 1], q[m - 1, 2], q[m - 1, 3]  # q_now
    w, x, y, z = quat_unit(
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )
    w = min(max(w, -1.0), 1.0)
    s = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(s, w)
    scale = angle / max(s, 1e-12) if s > 1e-9 else 2.0  # angle / s → 2 as s → 0
    dt = t[m - 1] - t[m - 2]
    ox, oy, oz = x * scale / dt, y * scale / dt, z * scale / dt  # ω [rad/s]
    for i in range(K):
        rx, ry, rz = tau[i] * ox, tau[i] * oy, tau[i] * oz
        angle = math.sqrt(rx * rx + ry * ry + rz * rz)
        half = 0.5 * angle
        f = math.sin(half) / max(angle, 1e-12) if angle > 1e-9 else 0.5 - angle**2 / 48.0
        ew, ex, ey, ez = math.cos(half), rx * f, ry * f, rz * f  # exp(τ·ω)
        quats[i, 0], quats[i, 1], quats[i, 2], quats[i, 3] = quat_unit(
            bw * ew - bx * ex - by * ey - bz * ez,
            bw * ex + bx * ew + by * ez - bz * ey,
            bw * ey - bx * ez + by * ew + bz * ex,
            bw * ez + bx * ey - by * ex + bz * ew,
        )
    quats[0, 0], quats[0, 1], quats[0, 2], quats[0, 3] = nw, nx, ny, nz
    return pos, quats, acceleration, used


def _warm_up() -> None:
    predictor = TrajectoryPredictor(PredictionConfig(), selection_period_s=0.144)
    for m in (1, 2, 5):
        t = np.arange(m, dtype=np.float64) * 0.144
        p = np.stack([0.01 * t, 0.02 * t**2, 0.3 + 0.0 * t], axis=1)
        q = np.tile([1.0, 0.0, 0.0, 0.0], (m, 1))
        predictor.predict(OperatorTrajectory(times_s=t, positions=p, orientations_wxyz=q), learn=False)
    predictor.window_size(np.arange(3) * 0.144, np.zeros((3, 3)))


register_warm_up(_warm_up)
