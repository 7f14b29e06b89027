"""§IV robot selection: the decision function Eq. (12) with hysteresis, and Eq. (13) the argmax.

- Eq. (12) ``Q_i = k_i · (A·Reval_i + B·dReval_i/dt)``, ``A + B = 1``, ``A, B ≥ 0``; ``k_i = k > 1`` for the
  robot executing the task, 1 for the others.
- ``A`` falls and ``B`` rises when high accelerations are expected. **Choice** (EQUATIONS.md §F): a clamped
  linear map of the predicted acceleration magnitude, ``A = a_max`` at or below ``accel_low``, ``a_min`` at
  or above ``accel_high``, linear between (:class:`config.schema.SelectionConfig`).
- ``dReval_i/dt``: least-squares slope of the last ``slope_cycles`` evaluations (:class:`RevalHistory`).
- Eq. (13) ``Rsel = argmax_i Q_i`` over the available robots; when no robot has ``Reval > 0`` nothing can
  continue safely: ``selected`` is None and the reason says why, robot by robot.

**Choice (beyond the paper, sign of Q):** when the bracket ``A·Reval + B·dReval/dt`` is negative (Reval
falling fast under a large B), multiplying by ``k > 1`` would *penalise* the active robot and invert the
hysteresis. :func:`decision_value` therefore divides by ``k`` for a negative bracket, so the active robot is
always favoured; ``literal=True`` keeps the paper's plain product.

**Beyond the paper (optional, ``SelectionConfig.auto_hysteresis``):** :class:`HysteresisTuner` raises ``k``
when transfers follow each other faster than ``min_transfer_interval_s`` and lets it decay back toward the
configured ``k``; with ``auto_hysteresis`` off it always returns the configured ``k``.

**Beyond the paper (urgency, ``urgency_availability``):** the hysteresis can keep the active robot selected
until it is too late for anybody to take over: the other robot's Av (Eq. 9) shrinks toward 0 as its
t_transf approaches the active robot's t'_imp, and once Av < 0 it is discarded. So when the best other
candidate (highest Q among the available robots other than the active one, Reval > 0) has
``0 ≤ Av < urgency_availability``, :func:`select_robot` selects it regardless of the hysteresis (and of Q):
the last moment at which a transfer can still finish before the predicted impact. ``None`` disables the rule
(the paper's Eq. (13) alone).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import SelectionConfig

Array = npt.NDArray[np.float64]


class SelectionInputError(ValueError):
    """Bad input to the decision function (NaN, negative acceleration, time going backwards)."""


def _finite(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise SelectionInputError(f"{name} must be finite, got {value!r}")
    return v


def accel_weights(acceleration: float, config: SelectionConfig) -> tuple[float, float]:
    """The (A, B) of Eq. (12) from the predicted acceleration magnitude [m/s²].

    ``A = a_max`` for ``acceleration ≤ accel_low``, ``a_min`` for ``acceleration ≥ accel_high``, linear
    between; ``B = 1 − A``. High expected accelerations shift the weight from the current Reval to its trend.
    """
    a = _finite("acceleration", acceleration)
    if a < 0.0:
        raise SelectionInputError(f"acceleration is a magnitude [m/s²], got {a}")
    s = (a - config.accel_low) / (config.accel_high - config.accel_low)
    s = min(max(s, 0.0), 1.0)  # clamp to the map's end points
    A = config.a_max + s * (config.a_min - config.a_max)
    return A, 1.0 - A


def reval_slope(times_s: npt.ArrayLike, revals: npt.ArrayLike, *, cycles: int) -> float:
    """dReval/dt [1/s]: least-squares slope of the last ``cycles`` evaluations.

    Args:
        times_s: (n,) evaluation times [s], increasing.
        revals: (n,) Reval values (Eq. 11).
        cycles: how many of the latest evaluations to fit (``SelectionConfig.slope_cycles``), ≥ 2.

    Returns:
        The slope; 0 with fewer than 2 evaluations or no time spread.
    """
    if cycles < 2:
        raise SelectionInputError(f"a slope needs at least 2 cycles, got {cycles}")
    t = np.asarray(times_s, dtype=np.float64).ravel()
    r = np.asarray(revals, dtype=np.float64).ravel()
    if t.shape != r.shape:
        raise SelectionInputError(f"times_s {t.shape} and revals {r.shape} differ in length")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(r))):
        raise SelectionInputError("times_s and revals must be finite")
    return _slope(t[-cycles:].tolist(), r[-cycles:].tolist())


def _slope(t: list[float], r: list[float]) -> float:
    """Least-squares slope ``Σ(t−t̄)(r−r̄) / Σ(t−t̄)²`` of a few finite points (0 below 2 or with no time spread).

    Plain Python floats: for the ≤ slope_cycles points of a cycle a loop beats a dozen numpy calls (~25 µs).
    """
    n = len(t)
    if n < 2:
        return 0.0
    t_mean = sum(t) / n
    r_mean = sum(r) / n
    dt = [x - t_mean for x in t]
    sxx = sum(d * d for d in dt)
    if sxx <= 1e-18:
        return 0.0
    return sum(d * (y - r_mean) for d, y in zip(dt, r, strict=True)) / sxx


class RevalHistory:
    """The recent evaluations (time, Reval) of one robot, bounded, feeding :func:`reval_slope`."""

    def __init__(self, *, max_len: int = 50) -> None:
        if max_len < 2:
            raise SelectionInputError(f"max_len must be ≥ 2, got {max_len}")
        self._times: deque[float] = deque(maxlen=max_len)
        self._values: deque[float] = deque(maxlen=max_len)

    def __len__(self) -> int:
        return len(self._times)

    @property
    def times_s(self) -> Array:
        """(n,) evaluation times [s], oldest first."""
        return np.array(self._times, dtype=np.float64)

    @property
    def values(self) -> Array:
        """(n,) Reval values, oldest first."""
        return np.array(self._values, dtype=np.float64)

    def append(self, time_s: float, reval: float) -> None:
        """Add an evaluation; a second one at the same time replaces the first; time may not go back."""
        t = _finite("time_s", time_s)
        r = _finite("reval", reval)
        if self._times and t < self._times[-1]:
            raise SelectionInputError(f"time went backwards: {t} < {self._times[-1]}")
        if self._times and t == self._times[-1]:
            self._values[-1] = r
            return
        self._times.append(t)
        self._values.append(r)

    def slope(self, *, cycles: int) -> float:
        """dReval/dt [1/s] over the last ``cycles`` evaluations (0 with fewer than 2)."""
        if cycles < 2:
            raise SelectionInputError(f"a slope needs at least 2 cycles, got {cycles}")
        first = max(len(self._times) - cycles, 0)  # only the fitted ones (append checked them)
        return _slope(
            list(itertools.islice(self._times, first, None)), list(itertools.islice(self._values, first, None))
        )

    def clear(self) -> None:
        self._times.clear()
        self._values.clear()


def decision_value(reval: float, dreval_dt: float, *, A: float, k_i: float = 1.0, literal: bool = False) -> float:
    """Eq. (12): ``Q_i = k_i · (A·Reval_i + B·dReval_i/dt)``, ``B = 1 − A``.

    Args:
        reval: Reval_i ∈ [0, 1] (Eq. 11).
        dreval_dt: its slope [1/s].
        A: weight of Reval ∈ [0, 1] (:func:`accel_weights`).
        k_i: hysteresis factor ≥ 1: the configured k for the robot executing the task, 1 for the others.
        literal: the paper's plain product even for a negative bracket (see the module's Choice): by
            default a negative bracket is divided by k_i so the active robot is still favoured.
    """
    A = _finite("A", A)
    if not 0.0 <= A <= 1.0:
        raise SelectionInputError(f"A must lie in [0, 1], got {A}")
    k_i = _finite("k_i", k_i)
    if k_i < 1.0:
        raise SelectionInputError(f"hysteresis k must be ≥ 1, got {k_i}")
    bracket = A * _finite("reval", reval) + (1.0 - A) * _finite("dreval_dt", dreval_dt)
    if bracket >= 0.0 or literal:
        return k_i * bracket
    return bracket / k_i


@dataclass(frozen=True)
class SelectionCandidate:
    """One robot as the selection sees it this cycle."""

    robot_id: str
    reval: float
    """Reval_i, Eq. (11), ∈ [0, 1]."""
    dreval_dt: float
    """Slope of recent Reval [1/s]."""
    available: bool = True
    """False when faulted or unable to take over in time (Av < 0): never selected."""
    reason: str | None = None
    """Why it is unavailable (or why its Reval is 0)."""
    availability: float = 1.0
    """Av, Eq. (9) (1 for the active robot); drives the urgency rule of :func:`select_robot`."""
    time_to_trouble_s: float = math.inf
    """Look-ahead: the active robot's time to trouble, another robot's grasp window [s]."""
    t_transf_s: float = 0.0
    """Its transfer time t_transf (Eq. 9) [s]; 0 for the active robot."""


@dataclass(frozen=True)
class Selection:
    """Eq. (13)'s outcome."""

    selected: str | None
    """Rsel; None when no robot can continue safely."""
    Q: dict[str, float]
    """Eq. (12) per robot (computed for unavailable robots too, for display; they are never chosen)."""
    hold_reason: str | None
    """Why the Virtual Robot must hold the object still; None when a robot was selected."""
    urgent: bool = False
    """The urgency rule (module docstring) picked ``selected`` over the hysteresis."""


def select_robot(
    candidates: Sequence[SelectionCandidate],
    *,
    active_id: str | None,
    A: float,
    hysteresis_k: float,
    literal: bool = False,
    urgency_availability: float | None = None,
    lookahead_margin_s: float | None = None,
) -> Selection:
    """Eq. (13): ``Rsel = argmax_i Q_i`` over the available robots with ``Reval > 0``, plus the urgency rule.

    Args:
        candidates: every robot of the cell, ids unique.
        active_id: the robot executing the task (gets ``k_i = hysteresis_k``), or None.
        A: Eq. (12) weight (:func:`accel_weights`).
        hysteresis_k: k ≥ 1 (``SelectionConfig.hysteresis_k`` or :meth:`HysteresisTuner.k`).
        literal: see :func:`decision_value`.
        urgency_availability: Av threshold in (0, 1] of the urgency rule (module docstring); None: off.
        lookahead_margin_s: the look-ahead rule (module docstring) with this margin [s]; None: off.

    Returns:
        The selection; ties go to the active robot, then to the earlier candidate.
    """
    if urgency_availability is not None:
        u = _finite("urgency_availability", urgency_availability)
        if not 0.0 < u <= 1.0:
            raise SelectionInputError(f"urgency_availability must lie in (0, 1], got {u}")
    ids = [c.robot_id for c in candidates]
    if len(set(ids)) != len(ids):
        raise SelectionInputError(f"robot ids must be unique, got {ids}")
    Q: dict[str, float] = {}
    best: SelectionCandidate | None = None
    best_q = -math.inf
    for c in candidates:
        k_i = hysteresis_k if c.robot_id == active_id else 1.0
        q = decision_value(c.reval, c.dreval_dt, A=A, k_i=k_i, literal=literal)
        Q[c.robot_id] = q
        if not c.available or not c.reval > 0.0:
            continue
        if q > best_q or (q == best_q and c.robot_id == active_id):
            best, best_q = c, q
    if lookahead_margin_s is not None and active_id is not None:
        handover = lookahead_handover(candidates, active_id=active_id, margin_s=lookahead_margin_s)
        if handover is not None:
            return Selection(selected=handover.robot_id, Q=Q, hold_reason=None, urgent=handover is not best)
    if urgency_availability is not None and active_id is not None and best is not None:
        others = [c for c in candidates if c.robot_id != active_id and c.available and c.reval > 0.0]
        if others:
            other = max(others, key=lambda c: Q[c.robot_id])
            if 0.0 <= _finite("availability", other.availability) < urgency_availability:
                return Selection(selected=other.robot_id, Q=Q, hold_reason=None, urgent=other is not best)
    if best is not None:
        return Selection(selected=best.robot_id, Q=Q, hold_reason=None)
    if not candidates:
        return Selection(selected=None, Q=Q, hold_reason="no robot in the cell")
    why = []
    for c in candidates:
        if not c.available:
            why.append(f"{c.robot_id}: {c.reason or 'unavailable'}")
        else:
            why.append(f"{c.robot_id}: {c.reason or 'Reval = 0'}")
    return Selection(selected=None, Q=Q, hold_reason="no robot can continue safely (" + "; ".join(why) + ")")


def lookahead_handover(
    candidates: Sequence[SelectionCandidate], *, active_id: str, margin_s: float
) -> SelectionCandidate | None:
    """The look-ahead rule: the robot to hand over to now, or None.

    When the active robot's time to trouble is shorter than what the best successor needs (its t_transf plus
    ``margin_s``), waiting for Eq. (13) to pick it would be too late: pick, among the other available robots
    with Reval > 0 whose grasp window outlasts the active robot's, the one whose window lasts longest (the
    grasp that keeps the chain going; ties: the shorter t_transf)."""
    active, successors = _successors(candidates, active_id)
    if active is None or not successors:
        return None
    best = max(successors, key=lambda c: (c.time_to_trouble_s, -c.t_transf_s))
    if active.time_to_trouble_s > best.t_transf_s + margin_s:
        return None  # there is still time: Eq. (13) and its hysteresis decide
    return best


def operator_speed_scale(
    candidates: Sequence[SelectionCandidate],
    *,
    active_id: str | None,
    margin_s: float,
    previous: float,
    minimum: float,
    recovery: float = 1.25,
) -> float:
    """The fraction of the operator's speed for the next cycle (beyond the paper, "slow down, don't stop").

    When the active robot's time to trouble ``t_trouble`` (measured at the current, possibly already slowed,
    speed) is shorter than what its best successor needs, ``t_need = t_transf + margin_s``, the operator is
    slowed so that it fits: ``s = previous · t_trouble / t_need``, clamped to [``minimum``, 1]. Otherwise the
    scale recovers by at most ``recovery``× per cycle. No successor at all: no slowdown (slowing only delays a
    hold that nothing can prevent)."""
    active, successors = _successors(candidates, active_id)
    if active is not None and successors:
        need = min(c.t_transf_s for c in successors) + margin_s
        if active.time_to_trouble_s < need:
            return min(1.0, max(minimum, previous * active.time_to_trouble_s / need))
    return min(1.0, previous * recovery)


def _successors(
    candidates: Sequence[SelectionCandidate], active_id: str | None
) -> tuple[SelectionCandidate | None, list[SelectionCandidate]]:
    """The active robot when it meets trouble within the look-ahead (else None), and the other available robots
    with Reval > 0 whose grasp window outlasts that trouble (the look-ahead's possible successors)."""
    active = next((c for c in candidates if c.robot_id == active_id), None)
    if active is None or math.isinf(active.time_to_trouble_s):
        return None, []
    return active, [
        c
        for c in candidates
        if c.robot_id != active_id
        and c.available
        and c.reval > 0.0
        and c.time_to_trouble_s > active.time_to_trouble_s
    ]


class HysteresisTuner:
    """Beyond the paper: tune the hysteresis k online from the observed transfer rate.

    A transfer ``dt`` seconds after the previous one, with ``dt < min_transfer_interval_s``, multiplies k by
    ``1 + gain·(1 − dt / min_transfer_interval_s)`` (capped at ``k_max``): ping-pong raises k at once.
    Between transfers k decays exponentially toward the configured k with time constant ``decay_time_s``.
    With ``config.auto_hysteresis`` off, :meth:`k` is always the configured ``hysteresis_k``.
    """

    def __init__(
        self,
        config: SelectionConfig,
        *,
        min_transfer_interval_s: float = 3.0,
        gain: float = 0.5,
        k_max: float = 3.0,
        decay_time_s: float = 20.0,
    ) -> None:
        if min_transfer_interval_s <= 0.0 or gain < 0.0 or decay_time_s <= 0.0:
            raise SelectionInputError("min_transfer_interval_s and decay_time_s must be > 0, gain ≥ 0")
        if k_max < config.hysteresis_k:
            raise SelectionInputError(f"k_max {k_max} is below the configured k {config.hysteresis_k}")
        self._enabled = config.auto_hysteresis
        self._k0 = config.hysteresis_k
        self._k_max = k_max
        self._interval = min_transfer_interval_s
        self._gain = gain
        self._tau = decay_time_s
        self._k_at = self._k0  # k at the time of the last change
        self._t_changed: float | None = None
        self._t_last_transfer: float | None = None

    @property
    def enabled(self) -> bool:
        return self._enabled

    def k(self, time_s: float) -> float:
        """The hysteresis k to use at ``time_s`` [s]."""
        if not self._enabled or self._t_changed is None:
            return self._k0
        elapsed = max(0.0, time_s - self._t_changed)
        # k(t) = k0 + (k_at − k0)·exp(−elapsed/τ)
        return self._k0 + (self._k_at - self._k0) * math.exp(-elapsed / self._tau)

    def note_transfer(self, time_s: float) -> float:
        """Record that the selection changed robot at ``time_s`` [s]; returns the new k."""
        t = _finite("time_s", time_s)
        if not self._enabled:
            return self._k0
        k_now = self.k(t)
        if self._t_last_transfer is not None:
            dt = t - self._t_last_transfer
            if dt < 0.0:
                raise SelectionInputError(f"time went backwards: {t} < {self._t_last_transfer}")
            if dt < self._interval:
                k_now = min(self._k_max, k_now * (1.0 + self._gain * (1.0 - dt / self._interval)))
        self._t_last_transfer = t
        self._k_at, self._t_changed = k_now, t
        return k_now
