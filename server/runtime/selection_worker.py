"""The evaluator (§III–IV) in a dedicated worker process, so that its numpy work never delays the T_c loop.

``Evaluator.evaluate`` is many small numpy calls that hold the GIL; in a thread of the service process it
delays the 18 ms command loop on a 2-core host (``benchmarks/bench_service.py --selection thread`` measures
it). Here it runs in its own process (``spawn``: safe next to uvicorn's threads), at a lower scheduling
priority (``os.nice``) so that the command loop wins the CPU when both want it.

The evaluator keeps state across cycles (prediction errors, Reval history, hysteresis), so it is constructed
inside the worker from the cell (sent as JSON). Each cycle sends one :class:`EvaluationInput` and receives one
:class:`SelectionResult` (both picklable frozen dataclasses of numpy arrays). Obstacle moves are forwarded to
the worker's collision scene before the next evaluation.

Faults: a result later than ``timeout_s`` or a dead worker raises :class:`SelectionWorkerError`; the worker is
then killed (a hung one could answer a stale cycle later) and :meth:`SelectionWorker.restart` brings up a
fresh one. The service holds on the error, with its message as the reason.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import multiprocessing as mp
import os
import time
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig, SelectionConfig
from robots.selection.selection_result import EvaluationInput, SelectionResult

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

WORKER_NICENESS = 5
"""Added to the worker's nice value: the command loop's process is scheduled first [nice steps]."""
STARTUP_TIMEOUT_S = 60.0
"""The worker must report ready (imports, ψ_ref) within this [s]."""


class SelectionWorkerError(RuntimeError):
    """The worker did not answer in time, died, or its evaluation raised; ``reason`` is the hold reason."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def _worker_main(conn: Connection, cell_json: str, niceness: int) -> None:  # pragma: no cover - child process
    """Child process: build the evaluator from the cell, then answer ``evaluate`` / ``obstacle`` requests."""
    with contextlib.suppress(OSError):
        os.nice(niceness)
    # the core's imports (and their compiled kernels' loading) run at the worker's lower priority
    from robots.compiled import warm_up
    from server.runtime.core import build_selection_core
    from server.runtime.heap_freeze import freeze_startup_heap

    cell = CellConfig.model_validate_json(cell_json)
    selection = build_selection_core(cell)
    warm_up()  # the first evaluation does not compile (robots/compiled.py)
    freeze_startup_heap("selection worker")  # a full collection no longer walks the core (heap_freeze.py)
    conn.send(("ready", os.getpid()))
    last_plan_s = 0.0  # how long the last chain look-ahead plan took [s] (wall)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        kind = msg[0]
        if kind == "stop":
            return
        if kind == "obstacle":
            selection.scene.set_obstacle_pose(msg[1], msg[2])
        elif kind == "selection":  # the evaluator reads cell.method.selection every cycle
            cell.method.selection = SelectionConfig.model_validate_json(msg[1])
        elif kind == "evaluate":
            seq, inp = msg[1], msg[2]
            t_request = time.perf_counter()
            try:
                period_s = cell.method.timing.selection_period_s
                result = selection.evaluate_and_plan(inp, selection_period_s=period_s)
                conn.send(("result", seq, result))
                # the chain look-ahead for the next cycle, after the answer; skipped when the next request is
                # already waiting (a loaded host): that cycle goes without it rather than late. A plan that took
                # over half the period is made every other cycle (the last one stays valid two periods), so the
                # worker never spends more than about half of a core on it
                if conn.poll(0):
                    selection.evaluator.drop_plan()
                elif last_plan_s > PLAN_EVERY_OTHER_FRACTION * period_s:
                    selection.evaluator.keep_plan()
                    last_plan_s = 0.0
                else:
                    t0 = time.perf_counter()
                    deadline = t_request + PLAN_DEADLINE_FRACTION * period_s

                    def time_up(deadline: float = deadline) -> bool:
                        return time.perf_counter() > deadline or conn.poll(0)

                    selection.evaluator.refresh_plan(should_stop=time_up)
                    last_plan_s = time.perf_counter() - t0
            except Exception as e:  # the service holds with this reason; the worker stays up
                logging.getLogger(__name__).exception("evaluation failed")
                conn.send(("error", seq, f"{type(e).__name__}: {e}"))


PLAN_DEADLINE_FRACTION = 0.8
"""A plan still running this fraction of T_s after its cycle's request arrived, or when the next request is
already waiting, is cut short (:meth:`Evaluator.refresh_plan`'s ``should_stop``): a loaded host makes a plan
take several periods of wall time, and the request after it waited until the service's timeout killed the
worker (issue 13's load run: the service held for the rest of the minute)."""

PLAN_EVERY_OTHER_FRACTION = 0.5
"""A chain look-ahead plan that took longer than this fraction of T_s is made again only every other cycle."""


class SelectionWorker:
    """One evaluator in a child process; see the module docstring.

    Args:
        cell: the cell (the worker builds its own arm models, scene and evaluator from it).
        timeout_s: an evaluation not answered within this is a fault [s].
    """

    def __init__(self, cell: CellConfig, *, timeout_s: float) -> None:
        if not timeout_s > 0.0:
            raise ValueError("timeout_s must be positive")
        self.cell = cell
        self.timeout_s = float(timeout_s)
        self._ctx = mp.get_context("spawn")
        self._process: BaseProcess | None = None
        self._conn: Connection | None = None
        self._seq = 0
        self.pid: int | None = None
        self.restarts = 0
        """Workers started after the first one [count]."""
        self._sent_selection = cell.method.selection.model_dump_json()
        """The §IV parameters the current worker has (it starts with the cell's)."""

    # ------------------------------------------------------------------ lifecycle

    @property
    def alive(self) -> bool:
        return self._process is not None and self._process.is_alive() and self._conn is not None

    def start(self) -> None:
        """Start the worker and wait until its evaluator is built (blocking; call via ``asyncio.to_thread``)."""
        if self.alive:
            return
        parent, child = self._ctx.Pipe(duplex=True)
        proc = self._ctx.Process(
            target=_worker_main,
            args=(child, self.cell.model_dump_json(), WORKER_NICENESS),
            name="vrobot-selection",
            daemon=True,
        )
        t0 = time.monotonic()
        proc.start()
        child.close()
        if not parent.poll(STARTUP_TIMEOUT_S):
            proc.kill()
            raise SelectionWorkerError(f"selection worker not ready within {STARTUP_TIMEOUT_S:.0f} s")
        try:
            kind, pid = parent.recv()
        except EOFError as e:
            raise SelectionWorkerError(f"selection worker died at start-up (exit code {proc.exitcode})") from e
        assert kind == "ready"
        self._process, self._conn, self.pid = proc, parent, int(pid)
        self._sent_selection = self.cell.method.selection.model_dump_json()
        logger.info("selection worker pid %d ready in %.2f s", pid, time.monotonic() - t0)

    def restart(self) -> None:
        """Kill the current worker (if any) and start a fresh one (blocking)."""
        self.kill()
        self.restarts += 1
        self.start()

    def kill(self) -> None:
        """Stop the worker at once (a hung or stale one)."""
        proc, conn = self._process, self._conn
        self._process, self._conn = None, None
        if conn is not None:
            with contextlib.suppress(OSError):
                conn.close()
        if proc is not None and proc.is_alive():
            proc.kill()
        if proc is not None:
            proc.join(2.0)

    def stop(self) -> None:
        """Ask the worker to exit, then make sure it has."""
        if self._conn is not None:
            with contextlib.suppress(OSError, BrokenPipeError):
                self._conn.send(("stop",))
        if self._process is not None:
            self._process.join(2.0)
        self.kill()

    # ------------------------------------------------------------------ requests

    def set_obstacle_pose(self, name: str, T_world_obstacle: Array) -> None:
        """Move a moveable obstacle (4, 4) in the worker's scene (applied before the next evaluation)."""
        conn = self._require()
        try:
            conn.send(("obstacle", name, np.asarray(T_world_obstacle, dtype=np.float64)))
        except (OSError, BrokenPipeError) as e:
            self.kill()
            raise SelectionWorkerError(f"selection worker died: {e}") from e

    def set_selection_config(self, selection: SelectionConfig) -> None:
        """Send the §IV parameters to the worker when they differ from the last ones sent (cheap otherwise)."""
        text = selection.model_dump_json()
        if text == self._sent_selection:
            return
        conn = self._require()
        try:
            conn.send(("selection", text))
        except (OSError, BrokenPipeError) as e:
            self.kill()
            raise SelectionWorkerError(f"selection worker died: {e}") from e
        self._sent_selection = text

    async def evaluate(self, inp: EvaluationInput) -> SelectionResult:
        """One selection cycle in the worker; raise :class:`SelectionWorkerError` on timeout or death."""
        conn = self._require()
        self._seq += 1
        seq = self._seq
        loop = asyncio.get_running_loop()
        done: asyncio.Future[tuple[str, int, SelectionResult | str]] = loop.create_future()

        def readable() -> None:
            if done.done():
                return
            try:
                done.set_result(conn.recv())
            except (EOFError, OSError) as e:
                done.set_exception(e)

        try:
            conn.send(("evaluate", seq, inp))
        except (OSError, BrokenPipeError) as e:
            self.kill()
            raise SelectionWorkerError(f"selection worker died: {e}") from e
        fd = conn.fileno()
        loop.add_reader(fd, readable)
        try:
            async with asyncio.timeout(self.timeout_s):  # not wait_for: see Val3Backend._run_session
                reply = await done
        except TimeoutError:
            self.kill()
            raise SelectionWorkerError(
                f"selection worker did not answer within {1000 * self.timeout_s:.0f} ms (killed)"
            ) from None
        except (EOFError, OSError):
            code = self._process.exitcode if self._process is not None else None
            self.kill()
            raise SelectionWorkerError(f"selection worker died (exit code {code})") from None
        finally:
            with contextlib.suppress(ValueError, OSError):
                loop.remove_reader(fd)
        kind, reply_seq, payload = reply
        if reply_seq != seq:  # cannot happen with one request in flight; never act on a stale cycle
            self.kill()
            raise SelectionWorkerError(f"selection worker answered cycle {reply_seq} for {seq} (killed)")
        if kind == "error" or not isinstance(payload, SelectionResult):
            raise SelectionWorkerError(f"selection failed: {payload}")
        return payload

    def _require(self) -> Connection:
        if self._conn is None or not self.alive:
            code = None if self._process is None else self._process.exitcode
            raise SelectionWorkerError(
                "selection worker not running" + ("" if code is None else f" (exit code {code})")
            )
        return self._conn


__all__ = ["SelectionWorker", "SelectionWorkerError"]
