"""What the service's clients need from it: the operator's WebSocket, the demo player and the console.

:class:`ServiceApi` is the contract; :class:`~server.virtual_robot_service.VirtualRobotService` satisfies it.
The clients import this module, never the service's: the demo player, which the service starts, no longer
imports the module that imports it, and the console can be driven by a stand-in in its tests.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig
from robots.planning.cell_controller import ControllerOutput
from robots.selection.selection_result import SelectionResult
from server.backends.arm_backend import ArmBackend
from server.recording.service_recording import ServiceRecording
from server.runtime.core import Core
from server.runtime.state_publisher import StatePublisher
from server.teleop.messages import OperatorCommand
from server.teleop.operator_target import OperatorTarget

Array = npt.NDArray[np.float64]


class ServiceApi(Protocol):
    """The service as its clients see it: its cell and timing, the operator slot and path, what it shows."""

    # ---------------------------------------------------------------- the cell, the clock, the core

    @property
    def cell(self) -> CellConfig: ...

    @property
    def token(self) -> str:
        """The operator token (compared in constant time)."""
        ...

    @property
    def clock(self) -> Callable[[], float]:
        """The service's monotonic clock [s] (simulated time in a simulated session)."""
        ...

    @property
    def comm_period_s(self) -> float:
        """T_c [s]."""
        ...

    @property
    def selection_period_s(self) -> float:
        """T_s [s]."""
        ...

    @property
    def core(self) -> Core | None:
        """The algorithm core; None when it was not built (the service runs held)."""
        ...

    @property
    def core_error(self) -> str | None:
        """Why the core is not there, or None."""
        ...

    # ---------------------------------------------------------------- the operator's slot and path

    def claim_operator(self, client: object) -> bool:
        """Make ``client`` the operator if nobody is."""
        ...

    def release_operator(self, client: object, *, reason: str = ...) -> None:
        """The operator left: hold until a new operator resumes."""
        ...

    @property
    def operator(self) -> object | None:
        """Who holds the operator slot (a WebSocket, a demo), or None."""
        ...

    def handle_command(self, msg: OperatorCommand, *, raw: str | None = None, source: str = ...) -> None:
        """Apply one operator command (recorded); raise ``ProtocolError`` (nothing changes) if refused."""
        ...

    def resume(self) -> None:
        """Release a hold; raise ``ProtocolError`` (cannot_resume) while it is unsafe."""
        ...

    @property
    def demo_names(self) -> tuple[str, ...]: ...

    def start_demo(self, name: str) -> None: ...

    def stop_demo(self) -> None: ...

    # ---------------------------------------------------------------- what it shows

    @property
    def target(self) -> OperatorTarget:
        """The operator's target (the demo reads its pose and its workspace flags)."""
        ...

    @property
    def T_world_object(self) -> Array:
        """(4, 4) where the object is."""
        ...

    @property
    def held(self) -> bool:
        """A hold is latched (until a resume)."""
        ...

    @property
    def hold_reason(self) -> str | None: ...

    @property
    def faults(self) -> Mapping[str, str]:
        """robot id → why it is faulted, for the arms faulted now."""
        ...

    @property
    def backends(self) -> Mapping[str, ArmBackend]: ...

    @property
    def last_output(self) -> ControllerOutput | None:
        """The controller's last tick (None before the first)."""
        ...

    @property
    def last_state(self) -> dict[str, Any] | None:
        """The last ``state`` message (docs/teleop-protocol.md; JSON), or None before the first cycle."""
        ...

    @property
    def last_result(self) -> SelectionResult | None: ...

    @property
    def recording(self) -> ServiceRecording: ...

    def subscribe(self) -> asyncio.Queue[str]:
        """A queue of every ``state`` message from now on (JSON text); give it back with :meth:`unsubscribe`."""
        ...

    def unsubscribe(self, q: asyncio.Queue[str]) -> None: ...

    @property
    def publisher(self) -> StatePublisher:
        """The state messages' fan-out (its :meth:`~StatePublisher.last_text_of`: the text clients got)."""
        ...

    @property
    def client_count(self) -> int:
        """WebSocket clients subscribed to states."""
        ...
