"""A cell whose arms are all val3 backends talking to controller emulators on loopback (tests, benchmarks).

:class:`EmulatedControllers` runs one :class:`~server.backends.val3.controller_emulator.ControllerEmulator`
per robot in a CHILD PROCESS (like separate controllers: a stall of the service's process, or its GIL, does
not stall them), each on ephemeral ports and started at the joints the cell controller expects the arm at
(``CellController.initial_q``: the initial holder at the IK of the object's initial pose, the others at
``home_q``). :meth:`EmulatedControllers.cell` is the cell with every robot's backend replaced by
``{kind: val3, host: 127.0.0.1, motion_port, state_port}`` of its emulator.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import multiprocessing
from collections.abc import Mapping
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Any

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig, Val3BackendConfig
from server.backends.val3.controller_emulator import ControllerEmulator

CALL_TIMEOUT_S = 10.0
"""Longest wait for one call into the emulators' loop [s]."""


def initial_joints(cell: CellConfig) -> dict[str, npt.NDArray[np.float64]]:
    """(6,) [rad] per robot where the cell controller expects it at start-up (``CellController.initial_q``)."""
    from server.runtime.core import build_core

    core = build_core(cell, selection=False)
    return {rid: np.asarray(q, dtype=np.float64) for rid, q in core.controller.initial_q.items()}


def _serve(conn: Connection, q_initial: dict[str, list[float]], options: dict[str, Any]) -> None:
    """The emulators' process: one asyncio loop, commands from ``conn`` (see :class:`EmulatedControllers`)."""
    logging.basicConfig(level=logging.WARNING)

    async def main() -> None:
        emulators = {
            rid: ControllerEmulator(0, 0, "127.0.0.1", q_initial=q, **options) for rid, q in q_initial.items()
        }
        loop = asyncio.get_running_loop()
        inbox: asyncio.Queue[tuple[Any, ...]] = asyncio.Queue()
        loop.add_reader(conn.fileno(), lambda: inbox.put_nowait(conn.recv()))
        while True:
            op, rid, *args = await inbox.get()
            try:
                if op == "quit":
                    for emulator in emulators.values():
                        await emulator.stop()
                    conn.send(("ok", None))
                    return
                emulator = emulators[rid]
                if op == "start":
                    await emulator.start()
                    result: Any = (emulator.motion_port, emulator.state_port)
                elif op == "stop":
                    await emulator.stop()
                    result = None
                elif op == "call":
                    name, call_args, call_kwargs = args
                    result = getattr(emulator, name)(*call_args, **call_kwargs)
                elif op == "get":
                    result = getattr(emulator, args[0])
                    result = list(result) if isinstance(result, list) else result
                else:
                    raise ValueError(f"unknown operation {op!r}")
                conn.send(("ok", result))
            except Exception as e:  # report to the caller, keep serving
                conn.send(("error", repr(e)))

    asyncio.run(main())


class EmulatedControllers:
    """One controller emulator per robot of ``cell``, all in one child process; a context manager.

    ``q_initial``: (6,) [rad] per robot (default :func:`initial_joints`); ``emulator_options`` go to every
    :class:`ControllerEmulator` (e.g. ``buffer_size``, ``feedback_period_s``). The emulators are driven
    through :meth:`start`, :meth:`stop`, :meth:`call` (a method, e.g. ``"fail_requests"``) and :meth:`get`
    (an attribute, e.g. ``"received"``: every JOINT_TRAJ_PT request it got, as ``ReceivedPoint``).
    """

    def __init__(
        self,
        cell: CellConfig,
        *,
        q_initial: Mapping[str, npt.ArrayLike] | None = None,
        **emulator_options: Any,
    ) -> None:
        self.base_cell = cell
        q0 = initial_joints(cell) if q_initial is None else dict(q_initial)
        self.q_initial = {r.id: [float(x) for x in np.asarray(q0[r.id]).reshape(6)] for r in cell.robots}
        self._options = emulator_options
        self.ports: dict[str, tuple[int, int]] = {}
        """(motion, state) port per robot, bound at the first start (kept across restarts)."""
        self._conn: Connection | None = None
        self._process: BaseProcess | None = None

    def __enter__(self) -> EmulatedControllers:
        ctx = multiprocessing.get_context("spawn")
        parent, child = ctx.Pipe()
        self._process = ctx.Process(
            target=_serve, args=(child, self.q_initial, self._options), name="controller-emulators", daemon=True
        )
        self._process.start()
        child.close()
        self._conn = parent
        for rid in self.q_initial:
            self.start(rid)
        return self

    def __exit__(self, *_exc: object) -> None:
        if self._process is None:
            return
        with contextlib.suppress(Exception):
            self._request("quit", "")
        self._process.join(CALL_TIMEOUT_S)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(CALL_TIMEOUT_S)
        if self._conn is not None:
            self._conn.close()
        self._process = self._conn = None

    def _request(self, op: str, robot_id: str, *args: Any) -> Any:
        if self._conn is None:
            raise RuntimeError("the emulators are not running (use EmulatedControllers as a context manager)")
        self._conn.send((op, robot_id, *args))
        if not self._conn.poll(CALL_TIMEOUT_S):
            raise TimeoutError(f"controller emulators did not answer {op} {robot_id}")
        status, result = self._conn.recv()
        if status != "ok":
            raise RuntimeError(f"controller emulator {robot_id}: {op} failed: {result}")
        return result

    @property
    def pid(self) -> int | None:
        """The emulators' process (SIGSTOP of it: every controller silent at once)."""
        return None if self._process is None else self._process.pid

    def start(self, robot_id: str) -> None:
        """(Re)start one emulator on its ports (the first start picks ephemeral ones)."""
        motion_port, state_port = self._request("start", robot_id)
        self.ports[robot_id] = (int(motion_port), int(state_port))

    def stop(self, robot_id: str) -> None:
        """Power one emulator off: both sockets closed, motion stopped (it keeps its joints and ports)."""
        self._request("stop", robot_id)

    def call(self, robot_id: str, method: str, *args: Any, **kwargs: Any) -> Any:
        """Call a method of one emulator (a fault switch: ``drop_link``, ``fail_requests``, ``send_garbage``,
        ``e_stop``, ``stop_feedback``, ``clear_faults``) and return its result."""
        return self._request("call", robot_id, method, args, kwargs)

    def get(self, robot_id: str, attribute: str) -> Any:
        """One attribute of one emulator (``received``, ``q``, ``max_buffer_occupancy``, ``state_clients``…)."""
        return self._request("get", robot_id, attribute)

    def cell(self, **backend_options: Any) -> CellConfig:
        """The cell with each robot on the val3 backend of its emulator (``backend_options``: e.g.
        ``reconnect_backoff_s``, ``feedback_timeout_s``)."""
        robots = [
            r.model_copy(
                update={
                    "backend": Val3BackendConfig(
                        host="127.0.0.1",
                        motion_port=self.ports[r.id][0],
                        state_port=self.ports[r.id][1],
                        **backend_options,
                    )
                }
            )
            for r in self.base_cell.robots
        ]
        return self.base_cell.model_copy(update={"robots": robots})


__all__ = ["EmulatedControllers", "initial_joints"]
