"""The Virtual Robot service on SIMULATED time: its own command and selection ticks, no sockets, no sleeps.

A :class:`SimulatedSession` builds a real :class:`~server.virtual_robot_service.VirtualRobotService` with
simulated arms (:class:`~server.backends.sim_backend.SimBackend`) and the evaluator in this process, all on one
injected :class:`SimulatedClock`. Each :meth:`SimulatedSession.step` is one communication period T_c: the clock
advances by T_c, every simulated arm moves toward its last command for T_c and publishes its joints, the
operator (a built-in demo, or the caller's hook) has its turn, the service's command tick runs, and every
T_s = round(T_s / T_c) ticks its selection tick runs (the evaluation and the approach planning in a thread, as
``--selection-in-thread``, awaited). The same code path as ``vrobot serve`` minus the event loop's timers, the
worker process and the network, so a scenario of a minute runs in seconds:

    session = SimulatedSession(load_cell("inspection"))
    session.send('{"type": "twist", "linear": [0, 0, 0], "angular": [0, 0, 0.25]}')  # -> [] (accepted)
    for _ in range(100):
        session.step()
    session.state()["object"]

:meth:`SimulatedSession.send` takes an operator message as the WebSocket's text frame and handles it as
``/ws/teleop`` does for the connected operator (parse, validate, ``handle_command``); it returns the replies
that client would get: ``[]`` when accepted, else one ``{"type": "error", "code": …, "message": …}``.

Used by ``scripts/simulate_demo.py``, the task table (``benchmarks/bench_tasks.py``) and ``vrobot replay``.
"""

from __future__ import annotations

import asyncio
import copy
import logging
from collections.abc import Callable, Coroutine, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from config.schema import CellConfig, MethodConfig
from robots.selection.selection_result import SelectionResult
from server.backends.sim_backend import SimBackend
from server.demo.demo_player import DemoPlayer
from server.teleop.messages import ErrorCode, Hello, ProtocolError, parse_client_message
from server.virtual_robot_service import VirtualRobotService

logger = logging.getLogger(__name__)

T = TypeVar("T")

CLOCK_START_S = 1000.0
"""The simulated monotonic clock's reading at the session's start [s] (any value: only differences count)."""
STALL_RANGE_S = (0.05, 0.15)
"""A simulated process stall lasts a uniform draw in this range [s] (this VM's stalls, ``bench_host_floor``)."""


class SimulatedClock:
    """A monotonic clock advanced by hand [s]; calling it reads it (the ``clock`` of the service's objects)."""

    def __init__(self, start_s: float = CLOCK_START_S) -> None:
        self.now_s = start_s
        """Current reading [s]."""

    def __call__(self) -> float:
        return self.now_s

    def advance(self, dt_s: float) -> None:
        """Move the clock forward by ``dt_s`` ≥ 0 [s]."""
        if not dt_s >= 0.0:
            raise ValueError(f"a monotonic clock cannot go back (dt_s = {dt_s})")
        self.now_s += dt_s


@dataclass
class _PendingResult:
    """A selection result on its way to the controller (the worker's compute time, ``result_delay_ticks``)."""

    ticks_left: int
    result: SelectionResult
    time_s: float
    computed_for_active: str | None


def with_method_overrides(cell: CellConfig, overrides: Mapping[str, Any] | None) -> CellConfig:
    """A copy of ``cell`` whose ``method`` has ``overrides`` merged in (nested dicts, e.g.
    ``{"selection": {"hysteresis_k": 2.0}}``), validated like the cell file: an unknown key raises."""
    if not overrides:
        return cell

    def merge(base: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
        out = dict(base)
        for key, value in extra.items():
            if isinstance(value, Mapping) and isinstance(out.get(key), dict):
                out[key] = merge(out[key], value)
            else:
                out[key] = copy.deepcopy(value)
        return out

    method = MethodConfig.model_validate(merge(cell.method.model_dump(), overrides))
    return cell.model_copy(update={"method": method})


class SimulatedSession:
    """The service on simulated time with one operator (this session, or a built-in demo); see the module."""

    def __init__(
        self,
        cell: CellConfig,
        *,
        method_overrides: Mapping[str, Any] | None = None,
        seed: int = 0,
        selection_offset: int = 0,
        selection_start_s: float = 0.0,
        result_delay_ticks: int = 0,
        stall_probability: float = 0.0,
        resume: bool = True,
        demo: str | None = None,
    ) -> None:
        """``selection_offset``: the selection ticks run that many command ticks later in the period (the live
        service's phase varies); ``result_delay_ticks``: each selection result reaches the controller that many
        command ticks after its tick (the worker's compute and planning time); ``stall_probability``: per tick,
        the whole process stalls ``STALL_RANGE_S`` (the arms move on, the service does not), drawn from
        ``seed``; ``resume``: start resumed (the service starts held, waiting for an operator's resume); ``demo``:
        the built-in demo (``pipe``, ``inspection``) that is the operator, one period per :meth:`step` (then
        :meth:`send` is refused as an observer's command would be).

        ``selection_start_s``: no selection tick before this simulated time [s] (the live service's selection
        loop starts once its worker process is up, seconds after the command loop; a replay starts it when the
        recording's did)."""
        cell = with_method_overrides(cell, method_overrides)
        if any(r.backend.kind != "sim" for r in cell.robots):
            raise ValueError("a simulated session needs every robot on the sim backend")
        self.cell = cell
        self.clock = SimulatedClock()
        self._loop = asyncio.new_event_loop()
        self.service = VirtualRobotService(cell, token="simulated", selection_worker=False, clock=self.clock)
        if self.service.core is None:
            raise RuntimeError(f"the algorithm core did not load: {self.service.core_error}")
        self.backends: dict[str, SimBackend] = {}
        for rid, backend in self.service.backends.items():
            assert isinstance(backend, SimBackend)
            self.backends[rid] = backend
            backend.simulate_period(0.0)  # the first feedback, before the first tick
        self.comm_period_s = self.service.comm_period_s
        self.selection_period_s = self.service.selection_period_s
        self.ticks_per_selection = max(1, round(self.selection_period_s / self.comm_period_s))
        self.selection_offset = selection_offset
        self.selection_start_s = selection_start_s
        self.result_delay_ticks = result_delay_ticks
        self.stall_probability = stall_probability
        self._rng = np.random.default_rng(seed)
        self._pending: list[_PendingResult] = []
        self.tick = 0
        """Command ticks run so far."""
        self.demo: DemoPlayer | None = None if demo is None else DemoPlayer.for_cell(self.service, demo)
        """The built-in demo playing as the operator, else None: this session is."""
        self._start_s = self.clock()
        self.service.claim_operator(self if self.demo is None else self.demo)
        if resume:
            self._run(self._resume())

    # ------------------------------------------------------------------ time

    @property
    def now_s(self) -> float:
        """Simulated time since the session started [s]."""
        return self.clock() - self._start_s

    def step(self, before_command: Callable[[SimulatedSession], object] | None = None) -> dict[str, Any] | None:
        """One communication period T_c (see the module); ``before_command(self)`` runs where an operator's
        message of this period arrives (after the arms' feedback, before the command tick; it may call
        :meth:`send`). Returns the ``state`` message when a selection tick ran in this period, else None."""
        return self._run(self._step(before_command))

    def run_for(self, seconds: float) -> None:
        """:meth:`step` for ``seconds`` [s] of simulated time."""
        for _ in range(round(seconds / self.comm_period_s)):
            self.step()

    async def _step(self, before_command: Callable[[SimulatedSession], object] | None) -> dict[str, Any] | None:
        svc = self.service
        tc = self.comm_period_s
        self.clock.advance(tc)
        if self.stall_probability > 0.0 and self._rng.random() < self.stall_probability:
            stall = float(self._rng.uniform(*STALL_RANGE_S))  # the service's process stalls; the arms move on
            self.clock.advance(stall)
            for backend in self.backends.values():
                backend.step(stall)
        for backend in self.backends.values():
            backend.simulate_period(tc)
        if self.demo is not None and self.demo.ending is None:
            self.demo.play_period()  # the service's own demo player, one period per T_c
        if before_command is not None:
            before_command(self)
        self._deliver()
        await svc._command_tick()
        k = self.tick
        self.tick += 1
        per = self.ticks_per_selection
        if k % per != (per - 1 + self.selection_offset) % per or self.now_s < self.selection_start_s - 1e-9:
            return None
        now = self.clock()
        if self.result_delay_ticks > 0:
            await self._delayed_selection_tick(now)
            svc.last_state = svc.state_message(now)
        else:
            await svc._selection_tick(now)
        return svc.last_state

    async def _delayed_selection_tick(self, now: float) -> None:
        """The service's selection tick, its result reaching the controller ``result_delay_ticks`` command
        ticks later (:meth:`_deliver`)."""
        svc = self.service
        svc.cycle += 1
        svc._trajectory.append((now, svc.target.position, svc.target.orientation_wxyz))
        active = getattr(svc.last_output, "active_id", None)
        result = await svc._evaluate(now)
        if result is not None:
            self._pending.append(_PendingResult(self.result_delay_ticks, result, now, active))

    def _deliver(self) -> None:
        """Count the pending results down one command tick; apply those that are due."""
        for item in list(self._pending):
            item.ticks_left -= 1
            if item.ticks_left <= 0:
                self._pending.remove(item)
                self.service.apply_selection(
                    item.result, time_s=item.time_s, computed_for_active=item.computed_for_active
                )

    # ------------------------------------------------------------------ the operator

    def send(self, raw_text: str) -> list[dict[str, Any]]:
        """One operator message as ``/ws/teleop`` handles it; the replies that client would get (``[]``:
        accepted; a refusal: one error message, and nothing changed)."""
        if self._loop.is_running():  # from a before_command hook, inside step()
            return self._handle(raw_text)
        return self._run(self._handle_async(raw_text))

    async def _handle_async(self, raw_text: str) -> list[dict[str, Any]]:
        return self._handle(raw_text)

    def _handle(self, raw_text: str) -> list[dict[str, Any]]:
        try:
            msg = parse_client_message(raw_text)
            if isinstance(msg, Hello):
                raise ProtocolError(ErrorCode.HELLO_REQUIRED, "hello only once, as the first message")
            if self.demo is not None:
                raise ProtocolError(ErrorCode.READ_ONLY, "a demo is the operator; observers cannot send commands")
            self.service.handle_command(msg)
        except ProtocolError as e:
            return [e.to_message()]
        return []

    async def _resume(self) -> None:
        self.service.resume()

    # ------------------------------------------------------------------ state

    def state(self) -> dict[str, Any]:
        """The service's ``state`` message now (docs/teleop-protocol.md)."""
        return self.service.state_message(self.clock())

    def close(self) -> None:
        """Release the event loop (the session cannot step afterwards)."""
        if not self._loop.is_closed():
            self._loop.run_until_complete(self._loop.shutdown_default_executor())
            self._loop.close()

    def __enter__(self) -> SimulatedSession:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def _run(self, coro: Coroutine[Any, Any, T]) -> T:
        return self._loop.run_until_complete(coro)


__all__ = ["SimulatedClock", "SimulatedSession", "with_method_overrides"]
