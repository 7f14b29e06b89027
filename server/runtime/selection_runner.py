"""Where a selection cycle runs, and the obstacle moves on their way to the scenes: :class:`SelectionRunner`.

In a worker process (:class:`~server.runtime.selection_worker.SelectionWorker`, the default: the evaluator's
many small numpy calls hold the GIL and would delay the command loop), or in a thread of the service's
process on the core's second scene (:attr:`~server.runtime.core.Core.selection`). Either way an obstacle
moved over REST reaches every scene between two evaluations, never during one, and a failed worker is
restarted in the background. The service decides what a failure means (it holds).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig, Pose
from robots.geometry.se3 import pose_matrix
from robots.selection.selection_result import EvaluationInput, SelectionResult
from server.runtime.core import Core
from server.runtime.selection_worker import SelectionWorker, SelectionWorkerError

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]


class SelectionRunner:
    """One selection cycle's evaluation, in ``worker`` or (None) a thread on ``core.selection``.

    Args:
        cell: the cell (its live ``method.selection`` reaches the worker's copy every cycle).
        core: the service's core (its command scene gets the obstacle moves too).
        worker: the worker process, or None to run in a thread (``core.selection`` must then be built).
        obstacle_poses: the obstacles' current poses (the service's, kept up to date): a restarted worker's
            scene starts from the cell and is brought to them.
    """

    def __init__(
        self, cell: CellConfig, core: Core, *, worker: SelectionWorker | None, obstacle_poses: Mapping[str, Pose]
    ) -> None:
        if worker is None and core.selection is None:
            raise ValueError("without a worker process the core must have its in-process selection")
        self.cell = cell
        self.core = core
        self.worker = worker
        self._obstacle_poses = obstacle_poses
        self._pending: dict[str, Array] = {}
        """Obstacle moves not yet in every scene (name → (4, 4) world pose)."""
        self._restart: asyncio.Task[None] | None = None

    @property
    def alive(self) -> bool:
        """An evaluation can run now (always in a thread; the worker while it is up)."""
        return self.worker is None or self.worker.alive

    def move_obstacle(self, name: str, T_world_obstacle: Array) -> None:
        """Move ``name`` in every scene before the next evaluation (a validated rigid pose (4, 4))."""
        self._pending[name] = T_world_obstacle

    def apply_obstacle_moves(self) -> None:
        """Bring this process's scenes to the pending moves (between two evaluations: no thread runs)."""
        for name, T in self._pending.items():
            self.core.scene.set_obstacle_pose(name, T)
            if self.core.selection is not None:
                self.core.selection.scene.set_obstacle_pose(name, T)

    async def evaluate(self, inp: EvaluationInput) -> SelectionResult:
        """One cycle (the evaluation, then the approach and idle planning); raise :class:`SelectionWorkerError`
        when the worker does not answer in time, died, or its evaluation raised."""
        worker = self.worker
        if worker is None:
            self._pending.clear()
            return await asyncio.to_thread(self._evaluate_in_thread, inp)
        for name, T in self._pending.items():
            worker.set_obstacle_pose(name, T)
        self._pending.clear()
        # §IV parameters changed live (console: hysteresis k, the A/B map) reach the worker's copy
        worker.set_selection_config(self.cell.method.selection)
        return await worker.evaluate(inp)

    def _evaluate_in_thread(self, inp: EvaluationInput) -> SelectionResult:
        """The worker's job in this process: the cycle, then the chain look-ahead for the next one."""
        selection = self.core.selection
        assert selection is not None
        result = selection.evaluate_and_plan(inp, selection_period_s=self.cell.method.timing.selection_period_s)
        # the chain look-ahead for the next cycle (the worker: after sending, cut short at its deadline). Here it
        # is made whole: this path also runs the simulated sessions (task table, scripted recordings and their
        # replays), which must not depend on the host's load
        selection.evaluator.refresh_plan()
        return result

    def restart_worker(self) -> None:
        """Bring up a fresh worker in the background (nothing when one is already coming up)."""
        if self.worker is None or (self._restart is not None and not self._restart.done()):
            return

        async def restart(worker: SelectionWorker) -> None:
            try:
                await asyncio.to_thread(worker.restart)
            except SelectionWorkerError as e:
                logger.error("selection worker restart failed: %s", e.reason)
                return
            # the fresh worker's scene starts from the cell: bring it to the obstacles' current poses
            for name, pose in self._obstacle_poses.items():
                self._pending.setdefault(name, pose_matrix(pose.position, pose.orientation))

        self._restart = asyncio.create_task(restart(self.worker), name="selection-worker-restart")

    async def stop(self) -> None:
        """End a restart under way and the worker."""
        if self._restart is not None:
            self._restart.cancel()
            with contextlib.suppress(asyncio.CancelledError, SelectionWorkerError):
                await self._restart
        if self.worker is not None:
            await asyncio.to_thread(self.worker.stop)
