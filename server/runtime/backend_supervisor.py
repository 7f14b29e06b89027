"""Backend supervision as pure logic: :meth:`BackendSupervisor.step` (``now``, each backend's report) → events.

Which arms are faulted, and why, from what each backend reports once per command tick: a lost link, a
controller fault, a following error (latched by :class:`~server.runtime.following_error.FollowingErrorWatchdog`
until a resume) or a feedback stream that went silent. No clock, no backend, no asyncio: the service reads its
backends into :class:`BackendReport` values and acts on the returned :class:`SupervisorStep` (hold on a new
fault, resync the arms whose fault cleared), so simulated time needs no monkeypatching.

A silence only counts when the process was awake to hear it: the backends' readers run on the service's own
loop, so after a stall of the loop itself (a loaded host) every stream looks old at the first tick. A stream
is stale when it was already old at the previous check and that check was awake, and so is this one. Awake:
on time (within the staleness limit of the check before it) AND the readers had a turn before it. After a
stall the command timer runs its catch-up ticks back to back without yielding: they follow each other
closely, but no reader has published in between, so they see the same old feedback and must not count. (A
backend that supervises its own feedback (val3) keeps the plain on-time rule: its silence is its own fault
report, only a missing first frame is judged here.)
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

FAULT_LOG_LEN = 256
"""Fault events kept (all robots)."""


@dataclass(frozen=True)
class FaultEvent:
    """An arm faulted (``cleared`` False) or its fault cleared (True)."""

    time_s: float
    """When the service saw it (monotonic [s])."""
    robot_id: str
    reason: str
    cleared: bool


@dataclass(frozen=True)
class BackendReport:
    """What one backend says at one check."""

    connected: bool
    faulted: bool
    """The controller reports a fault (e-stop, drives off, FAILURE replies...)."""
    reason: str | None
    """The backend's own words for either."""
    feedback_time_s: float | None
    """When its latest feedback frame arrived (monotonic [s]); None before the first."""
    supervises_feedback: bool
    """It watches its own feedback stream (val3): a silence is its own fault report."""
    following_error: str | None = None
    """The following-error watchdog's latched fault for this arm, or None."""


@dataclass(frozen=True)
class SupervisorStep:
    """What changed at one check."""

    faulted: tuple[FaultEvent, ...] = ()
    """Arms that were sound and are faulted now (the service holds)."""
    changed: tuple[FaultEvent, ...] = ()
    """Arms still faulted, for a new reason (a link that died, then reconnects and waits for feedback)."""
    cleared: tuple[FaultEvent, ...] = ()
    """Arms whose fault cleared (the service continues them from their measured joints)."""


@dataclass
class BackendSupervisor:
    """The faulted arms and their log, updated by :meth:`step` (see the module docstring).

    Args:
        stale_s: a backend without feedback this long is faulted [s].
        started_at_s: when supervision started (the age of a stream that never published) [s].
    """

    stale_s: float
    started_at_s: float
    faults: dict[str, str] = field(default_factory=dict)
    """The arms faulted now, with the reason (never selected nor commanded)."""
    fault_log: deque[FaultEvent] = field(default_factory=lambda: deque(maxlen=FAULT_LOG_LEN))
    """Every fault and its clearing, latest last: a fault shorter than a client's polling period (a link reset
    and reconnected within 0.3 s) is still seen here and in ``/api/robots/{id}``."""
    _prev_check_s: float | None = None
    """When the backends were last checked [s]: a feedback silence counts only while awake."""
    _prev_awake: bool = False
    """The previous check ran on time (within the staleness limit of the one before it)."""
    _old_feedback: dict[str, bool] = field(default_factory=dict)
    """Per robot: its feedback was already older than the staleness limit at the previous check."""

    def step(
        self, now: float, reports: Mapping[str, BackendReport], *, readers_had_turn: bool = True
    ) -> SupervisorStep:
        """One check of every backend at ``now`` [s].

        ``readers_had_turn``: the loop's other tasks (the backends' readers) ran since the previous check (False
        for a tick the command timer runs straight after an overrun one, without sleeping).
        """
        on_time = self._prev_check_s is not None and now - self._prev_check_s <= self.stale_s
        prev_awake = self._prev_awake
        self._prev_awake = on_time and readers_had_turn
        self._prev_check_s = now
        awake_strict = on_time and readers_had_turn and prev_awake
        faulted: list[FaultEvent] = []
        changed: list[FaultEvent] = []
        cleared: list[FaultEvent] = []
        for rid, r in reports.items():
            reason: str | None = None
            # a backend with its own watchdog (val3) reports silence as a fault itself
            t_fb = r.feedback_time_s
            old = t_fb is None or (not r.supervises_feedback and now - t_fb > self.stale_s)
            was_old = self._old_feedback.get(rid, False)
            self._old_feedback[rid] = old
            if r.following_error is not None:
                reason = r.following_error  # latched until the operator resumes
            elif not r.connected:
                reason = f"disconnected: {r.reason or 'link lost'}"
            elif r.faulted:
                reason = f"faulted: {r.reason or 'controller error'}"
            elif old and was_old and (on_time if r.supervises_feedback else awake_strict):
                since = t_fb if t_fb is not None else self.started_at_s
                reason = f"no feedback for {1000 * (now - since):.0f} ms"
            elif old and rid in self.faults and self.faults[rid].startswith("no feedback"):
                continue  # still silent: keep the fault
            if reason is not None and rid not in self.faults:
                faulted.append(self._set(rid, reason, now))
            elif (
                reason is not None
                and reason != self.faults[rid]
                and not (reason.startswith("no feedback") and self.faults[rid].startswith("no feedback"))
            ):
                changed.append(self._set(rid, reason, now))  # the log keeps each reason
            elif reason is None and rid in self.faults:
                cleared.append(self.clear(rid, now))
        return SupervisorStep(tuple(faulted), tuple(changed), tuple(cleared))

    def fault(self, rid: str, reason: str, now: float) -> bool:
        """Fault ``rid`` (a command its backend refused, a following error); True when it was sound before."""
        new = rid not in self.faults
        self._set(rid, reason, now)
        return new

    def clear(self, rid: str, now: float) -> FaultEvent:
        """``rid``'s fault is over (its backend is sound again, or the operator resumed a following error)."""
        event = FaultEvent(now, rid, self.faults.pop(rid), cleared=True)
        self.fault_log.append(event)
        return event

    def log_of(self, rid: str) -> Iterable[FaultEvent]:
        """``rid``'s faults and clearings, oldest first."""
        return (e for e in self.fault_log if e.robot_id == rid)

    def _set(self, rid: str, reason: str, now: float) -> FaultEvent:
        event = FaultEvent(now, rid, reason, cleared=False)
        self.faults[rid] = reason
        self.fault_log.append(event)
        return event
