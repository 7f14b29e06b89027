"""The service's figures in Prometheus format (``GET /metrics``, prometheus-client).

One :class:`ServicePrometheus` per service, with its own registry (several services run in one test process):

- ``vrobot_command_jitter_seconds`` (histogram): how late each 18 ms command tick woke;
- ``vrobot_command_latency_seconds`` (histogram): operator command accepted → first joint command with it;
- ``vrobot_selection_compute_seconds`` (histogram): one selection (evaluate + plan + IPC);
- ``vrobot_missed_deadlines_total{loop}``: command or selection deadlines that passed without a tick;
- ``vrobot_holds_total{reason}``: latched holds, by kind of reason (:func:`hold_kind`: a reason's text carries
  times and arm names, a label must take few values);
- ``vrobot_faults_total{robot}``, ``vrobot_transfers_total``, ``vrobot_commands_sent_total``;
- ``vrobot_clients``, ``vrobot_operator_connected``, ``vrobot_held`` (gauges read at scrape time).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from prometheus_client import CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, Metric
from prometheus_client.registry import Collector

CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"
"""The Prometheus text exposition format."""

JITTER_BUCKETS_S = (0.0001, 0.0002, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.018, 0.036, 0.072, 0.144)
"""Command-tick lateness buckets [s], up to 8 periods."""
LATENCY_BUCKETS_S = (0.002, 0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.1, 0.2, 0.5)
"""Operator → joint command buckets [s] (the goal is 20 ms)."""
COMPUTE_BUCKETS_S = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.144, 0.3, 0.6)
"""Selection compute buckets [s] (the budget is T_s = 144 ms)."""

HOLD_KINDS = (
    ("operator hold", "operator"),
    ("over REST", "rest"),
    ("console", "console"),
    ("operator disconnected", "operator_disconnected"),
    ("demo", "demo"),
    ("following error", "following_error"),
    ("no feedback", "feedback_silence"),
    ("disconnected", "link_lost"),
    ("command refused", "command_refused"),
    ("faulted", "arm_fault"),
    ("selection worker", "selection_worker"),
    ("internal error", "internal_error"),
    ("shutting down", "shutdown"),
    ("core", "core"),
)
"""(text in the reason, label), first match wins."""


def hold_kind(reason: str) -> str:
    """The ``reason`` label of a hold: a few fixed values, ``other`` for any reason not listed."""
    for text, kind in HOLD_KINDS:
        if text in reason:
            return kind
    return "other"


class _ScrapeTime(Collector):
    """Values the service already keeps, read when /metrics is scraped (never two copies of one count)."""

    def __init__(self, read: Callable[[], dict[str, float]]) -> None:
        self._read = read

    def collect(self) -> Iterable[Metric]:
        v = self._read()
        missed = CounterMetricFamily("vrobot_missed_deadlines", "Deadlines passed without a tick", labels=["loop"])
        missed.add_metric(["command"], v["command_missed"])
        missed.add_metric(["selection"], v["selection_missed"])
        yield missed
        yield CounterMetricFamily("vrobot_commands_sent", "Joint commands sent to the arms", value=v["commands"])
        yield GaugeMetricFamily("vrobot_clients", "WebSocket clients receiving states", value=v["clients"])
        yield GaugeMetricFamily("vrobot_operator_connected", "1 while an operator is on", value=v["operator"])
        yield GaugeMetricFamily("vrobot_held", "1 while the Virtual Robot is held", value=v["held"])


class ServicePrometheus:
    """The registry and the event metrics; ``read`` gives the scrape-time values (see :class:`_ScrapeTime`)."""

    def __init__(self, read: Callable[[], dict[str, float]]) -> None:
        self.registry = CollectorRegistry()  # _ScrapeTime is collected at scrape time only
        r = self.registry
        self.command_jitter_s = Histogram(
            "vrobot_command_jitter_seconds", "Command tick lateness [s]", buckets=JITTER_BUCKETS_S, registry=r
        )
        self.command_latency_s = Histogram(
            "vrobot_command_latency_seconds",
            "Operator command accepted to first joint command with it [s]",
            buckets=LATENCY_BUCKETS_S,
            registry=r,
        )
        self.selection_compute_s = Histogram(
            "vrobot_selection_compute_seconds",
            "One selection: evaluate, plan and IPC [s]",
            buckets=COMPUTE_BUCKETS_S,
            registry=r,
        )
        self.holds = Counter("vrobot_holds", "Latched holds by kind of reason", ["reason"], registry=r)
        self.faults = Counter("vrobot_faults", "Arm faults", ["robot"], registry=r)
        self.transfers = Counter("vrobot_transfers", "Completed transfers (the active arm changed)", registry=r)
        r.register(_ScrapeTime(read))
        self._active: str | None = None

    def hold(self, reason: str) -> None:
        self.holds.labels(hold_kind(reason)).inc()

    def fault(self, robot_id: str) -> None:
        self.faults.labels(robot_id).inc()

    def active_arm(self, robot_id: str | None) -> None:
        """The controller's active arm this tick: a change from one arm to another is a transfer."""
        if robot_id is not None and self._active is not None and robot_id != self._active:
            self.transfers.inc()
        if robot_id is not None:
            self._active = robot_id

    def exposition(self) -> bytes:
        """The registry in the text format."""
        return generate_latest(self.registry)


__all__ = ["CONTENT_TYPE", "ServicePrometheus", "hold_kind"]
