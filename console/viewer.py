"""The console's entry point: :func:`start_console` starts viser on its own port and a refresh thread.

The scene is built once. The refresh thread wakes twice per selection period, and only when the service
published a new ``state`` (a new ``cycle``) does it update poses and values, inside ``server.atomic()``.
It reads the service's latest values and never waits on the service's loop, so a slow browser or many
consoles cannot delay a selection cycle (measured by ``python -m benchmarks.bench_console``).
"""

from __future__ import annotations

import asyncio
import logging
import threading
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import viser

from console.cell_scene import CellScene
from console.controls import OperatorControls, operator_speed_text
from console.ellipsoids import EllipsoidLayer
from console.index_graphs import IndexGraphs, IndexHistory
from console.prediction_layer import PredictionLayer
from console.service_view import RuntimeServiceView, ServiceView

if TYPE_CHECKING:
    from server.service_api import ServiceApi

logger = logging.getLogger(__name__)


@dataclass
class ConsoleHandle:
    """A running console. ``port`` is the one viser bound (it moves up when the asked one is busy)."""

    server: viser.ViserServer
    port: int
    host: str
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None
    console: Console | None = None
    """The scene, graphs and controls (tests read its ``history``)."""
    cycles_drawn: int = 0
    """State messages drawn so far (tests and the benchmark read it)."""

    def stop(self) -> None:
        """Stop the refresh thread and the viser server (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self.server.stop()


class Console:
    """The scene, the graphs and every client's controls, refreshed from one :class:`ServiceView`."""

    def __init__(self, server: viser.ViserServer, view: ServiceView, *, token: str) -> None:
        self.server = server
        self.view = view
        cell = view.cell
        server.gui.configure_theme(control_width="large", dark_mode=False)
        self.scene = CellScene(server.scene, cell, view.arms)
        self.ellipsoids = EllipsoidLayer(server.scene, [r.id for r in cell.robots], self.scene.colors)
        self.prediction = PredictionLayer(server.scene, coverage_sigmas=cell.method.dexterity.coverage_sigmas)
        self.history = IndexHistory([r.id for r in cell.robots])
        self.phase_text = server.gui.add_markdown("**waiting for the service**")
        self.graphs = IndexGraphs(server.gui, self.history, self.scene.colors)
        self._controls: dict[int, OperatorControls] = {}
        self._lock = threading.Lock()
        self._last_cycle: int | None = None

        @server.on_client_connect
        def _(client: viser.ClientHandle) -> None:
            controls = OperatorControls(client, view, token=token)
            with self._lock:
                self._controls[client.client_id] = controls
            controls.refresh(view.latest_state())

        @server.on_client_disconnect
        def _(client: viser.ClientHandle) -> None:
            with self._lock:
                self._controls.pop(client.client_id, None)

    def refresh(self) -> bool:
        """Draw the latest state if it is new; return whether something was drawn."""
        state = self.view.latest_state()
        if state is None or state.get("cycle") == self._last_cycle:
            return False
        self._last_cycle = state.get("cycle")
        result = self.view.latest_result()
        with self.server.atomic():
            self.scene.update(state)
            ellipsoids = {} if result is None else {rid: ev.ellipsoid for rid, ev in result.robots.items()}
            self.ellipsoids.update(ellipsoids, state.get("active"))
            self.prediction.update(None if result is None else result.prediction)
            transfer = state.get("transfer") or {}
            phase = transfer.get("phase", "none")
            text = f"**active: {state.get('active') or '—'}** · transfer: {phase}"
            if phase != "none":
                text += f" ({transfer.get('from')} → {transfer.get('to')})"
            if float(state.get("operator_speed_scale") or 1.0) < 1.0:
                text += f"  \n{operator_speed_text(state)}"
            if state.get("held"):
                text += f"  \n**HELD — {state.get('reason')}**"
            self.phase_text.content = text
            if self.history.push(state):
                self.graphs.update()
            with self._lock:
                controls = list(self._controls.values())
            for c in controls:
                c.refresh(state)
        return True


def start_console(service: ServiceApi, *, host: str = "127.0.0.1", port: int = 8080) -> ConsoleHandle:
    """Start the 3D console for ``service`` (a :class:`~server.service_api.ServiceApi`), on the service's loop.

    ``host`` defaults to loopback: nothing outside this machine reaches the console unless asked.
    """
    loop = asyncio.get_running_loop()
    view = RuntimeServiceView(service, loop=loop)
    server = viser.ViserServer(host=host, port=port, verbose=False)
    bound = int(server.get_port())
    if bound != port:
        logger.warning("viewer port %d busy: the console listens on %d", port, bound)
    console = Console(server, view, token=service.token)
    handle = ConsoleHandle(server=server, port=bound, host=host, console=console)
    period_s = float(view.cell.method.timing.selection_period_s)

    def run() -> None:
        while not handle._stop.wait(period_s / 2.0):
            try:
                if console.refresh():
                    handle.cycles_drawn += 1
            except Exception:  # a drawing bug must not end the console; the service is unaffected
                logger.exception("console refresh failed")

    handle._thread = threading.Thread(target=run, name="console-refresh", daemon=True)
    handle._thread.start()
    logger.info("console on http://%s:%d", host, bound)
    return handle
