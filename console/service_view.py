"""The seam between the console and the service: what the console reads, and the commands it may send.

The console runs in viser's threads; the service runs on its asyncio loop. The console only *reads* the
service's latest published values (each replaced whole, never mutated, so a read from another thread sees
one consistent object) and *sends* commands, which :class:`RuntimeServiceView` hands to the service's loop
with ``loop.call_soon_threadsafe`` and applies there, between two cycles. The operator's commands are the
teleop protocol's own (:mod:`server.teleop.messages`: hold, resume, an absolute pose) and take the operator's
one path, ``handle_command`` (checked and recorded as a WebSocket operator's are); only the selection
parameters and the demos are the console's. The service is seen through
:class:`server.service_api.ServiceApi` (a type only: nothing else of the server is imported here).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig, SelectionConfig
from robots.selection.selection_result import SelectionResult
from server.teleop.messages import OperatorCommand

if TYPE_CHECKING:
    from server.service_api import ServiceApi

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]


class CapsuleLike(Protocol):
    """One collision capsule of an arm (``robots.kinematics.arm_model.CapsuleSpec``)."""

    @property
    def name(self) -> str: ...

    @property
    def radius(self) -> float:
        """[m]"""
        ...

    @property
    def half_length(self) -> float:
        """Half the axis segment's length [m]."""
        ...


class ArmLike(Protocol):
    """What the console draws of an ``ArmModel``."""

    @property
    def robot_id(self) -> str: ...

    @property
    def capsules(self) -> Sequence[CapsuleLike]:
        """The collision capsules (:class:`CapsuleLike`), in the order of :meth:`capsule_segments`."""
        ...

    def capsule_segments(self, Q: npt.ArrayLike, *, jaw_width: float | None = None) -> Array:
        """(n, n_caps, 2, 3) world end points of each capsule's axis [m]."""
        ...


# ------------------------------------------------------------------------------------------------------
# Commands the console sends (operator controls and the gizmo)


@dataclass(frozen=True)
class SelectionParametersRequest:
    """New §IV parameters (Eq. 12): hysteresis k and the A/B map; ``None`` keeps a value."""

    hysteresis_k: float | None = None
    accel_low: float | None = None
    """[m/s²]"""
    accel_high: float | None = None
    """[m/s²]"""
    a_min: float | None = None
    a_max: float | None = None


@dataclass(frozen=True)
class DemoRequest:
    """Start a built-in demo trajectory by name, or stop the running one (``name=None``)."""

    name: str | None


ConsoleCommand = OperatorCommand | SelectionParametersRequest | DemoRequest
"""The operator's commands (hold, resume, the gizmo's absolute pose: the teleop protocol's), and the console's."""


class ConsoleCommandError(RuntimeError):
    """The service refused a console command; nothing changed."""


# ------------------------------------------------------------------------------------------------------
# What the console reads


@dataclass(frozen=True)
class BackendStatus:
    robot_id: str
    kind: str
    """``sim`` or ``val3``."""
    connected: bool
    faulted: bool
    reason: str | None


@dataclass(frozen=True)
class ServiceStatus:
    backends: tuple[BackendStatus, ...]
    operator_connected: bool
    """Someone holds the operator slot (a WebSocket operator or a demo)."""
    clients: int
    """WebSocket clients subscribed to states."""
    warnings: tuple[str, ...]
    """Problems an operator must see (core not loaded, faults, a recording that stopped)."""
    recording: str = "off"
    """The session recording: its file, size and dropped messages, or why it stopped."""


class ServiceView(Protocol):
    """Everything the console needs from the service."""

    @property
    def cell(self) -> CellConfig: ...

    @property
    def arms(self) -> Mapping[str, ArmLike]:
        """robot id → arm model; empty while the algorithm core is not loaded."""
        ...

    @property
    def demo_names(self) -> tuple[str, ...]: ...

    def latest_state(self) -> Mapping[str, Any] | None:
        """The last ``state`` message (docs/teleop-protocol.md), or None before the first cycle."""
        ...

    def latest_result(self) -> SelectionResult | None:
        """The last selection cycle's result (ellipsoids, prediction), or None."""
        ...

    def status(self) -> ServiceStatus: ...

    def submit(self, command: ConsoleCommand) -> concurrent.futures.Future[None]:
        """Apply ``command`` on the service's loop; the future raises :class:`ConsoleCommandError`."""
        ...


class RuntimeServiceView:
    """Adapts the service (:class:`server.service_api.ServiceApi`) to :class:`ServiceView`.

    Must be built on the service's loop thread (``loop`` defaults to the running one).
    """

    def __init__(self, service: ServiceApi, *, loop: asyncio.AbstractEventLoop | None = None) -> None:
        self._service = service
        self._loop = loop if loop is not None else asyncio.get_running_loop()
        self._own_arms: dict[str, ArmLike] | None = None

    @property
    def cell(self) -> CellConfig:
        return self._service.cell

    @property
    def arms(self) -> Mapping[str, ArmLike]:
        core = self._service.core
        if core is not None:
            return dict(core.arms)
        if self._own_arms is None:  # the core did not load (the service holds): still draw the arms
            self._own_arms = {}
            try:
                from robots.kinematics.arm_model import ArmModel

                for r in self.cell.robots:
                    self._own_arms[r.id] = ArmModel(r, self.cell.gripper)
            except Exception as e:
                logger.warning("console: cannot build the arm models to draw: %s", e)
        return self._own_arms

    @property
    def demo_names(self) -> tuple[str, ...]:
        return self._service.demo_names

    def latest_state(self) -> Mapping[str, Any] | None:
        return self._service.last_state

    def latest_result(self) -> SelectionResult | None:
        return self._service.last_result

    def status(self) -> ServiceStatus:
        s = self._service
        backends = []
        for r in s.cell.robots:
            st = s.backends[r.id].status()
            backends.append(BackendStatus(r.id, r.backend.kind, st.connected, st.faulted, st.reason))
        warnings: list[str] = []
        if s.core_error:
            warnings.append(s.core_error)
        warnings.extend(f"{rid}: {why}" for rid, why in s.faults.items())
        recording = "off"
        rec = s.recording.recorder
        if rec is not None and rec.status.enabled:
            st_rec = rec.status
            if st_rec.error is not None:
                recording = f"stopped: {st_rec.error}"
                warnings.append(f"recording stopped: {st_rec.error}")
            else:
                name = (st_rec.path or "").rsplit("/", 1)[-1]
                recording = f"{name} · {st_rec.bytes / 1e6:.1f} MB · {st_rec.dropped} dropped"
        return ServiceStatus(
            backends=tuple(backends),
            operator_connected=s.operator is not None,
            clients=s.client_count,
            warnings=tuple(warnings),
            recording=recording,
        )

    def submit(self, command: ConsoleCommand) -> concurrent.futures.Future[None]:
        done: concurrent.futures.Future[None] = concurrent.futures.Future()

        def apply() -> None:
            try:
                self._apply(command)
            except ConsoleCommandError as e:
                done.set_exception(e)
            except Exception as e:  # the service's own refusals (ProtocolError, ValidationError)
                done.set_exception(ConsoleCommandError(str(e)))
            else:
                done.set_result(None)

        self._loop.call_soon_threadsafe(apply)
        return done

    # -------------------------------------------------------------------------------- on the loop thread

    def _apply(self, command: ConsoleCommand) -> None:
        s = self._service
        if isinstance(command, SelectionParametersRequest):
            apply_selection_parameters(s.cell.method.selection, command)
        elif isinstance(command, DemoRequest):
            if command.name is None:
                s.stop_demo()
            else:
                s.start_demo(command.name)
        else:  # the operator's path: refused while held, checked and recorded like a WebSocket operator's
            s.handle_command(command, source="console")


def apply_selection_parameters(live: SelectionConfig, request: SelectionParametersRequest) -> None:
    """Validate the new §IV parameters as a whole, then set them on ``live``; invalid ones change nothing.

    The whole set is validated first (k ≥ 1, accel_low < accel_high, a_min ≤ a_max), so the live config
    never passes through an invalid combination; the evaluator reads it at its next cycle.
    """
    changes = {
        name: float(value)
        for name in ("hysteresis_k", "accel_low", "accel_high", "a_min", "a_max")
        if (value := getattr(request, name)) is not None
    }
    if not all(np.isfinite(v) for v in changes.values()):
        raise ConsoleCommandError(f"non-finite selection parameter in {changes}")
    try:
        checked = SelectionConfig.model_validate({**live.model_dump(), **changes})
    except ValueError as e:
        raise ConsoleCommandError(f"invalid selection parameters: {e}") from None
    for name in changes:
        live.__dict__[name] = getattr(checked, name)  # already validated together above
    logger.info("selection parameters set from the console: %s", changes)
