"""A Python client of the /ws/teleop protocol (docs/teleop-protocol.md): what every scripted client needs.

    async with TeleopClient.connect("127.0.0.1:8000", token=token) as robot:
        async with robot.twist_stream() as twist:      # the deadman is fed while the block runs
            twist.set(linear=(0.0, 0.02, 0.0), angular=(0.0, 0.0, 0.1))
            await asyncio.sleep(2.0)
        state = await robot.hold()                     # the first state that shows the hold
        async for state in robot.states():             # typed StateMessage, one per selection period
            ...

A refused command comes back asynchronously (accepted ones get no reply): the client raises it as
:class:`CommandRefusedError` from its next call (or the ``states()`` iterator). ``hold()`` and ``resume()`` wait
for the state that shows them, or raise the refusal (``cannot_resume``). Connection errors are
:class:`TeleopClientError` subclasses; the server's ``unauthorized`` is :class:`UnauthorizedError`,
``operator_taken`` :class:`OperatorTakenError` (unless ``allow_observer=True``).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import asynccontextmanager
from types import TracebackType
from typing import Any, Literal

import websockets
from websockets.asyncio.client import ClientConnection

from server.teleop.messages import ErrorCode, ErrorMessage, StateMessage, Welcome

logger = logging.getLogger(__name__)

STATE_BUFFER = 64
"""States kept for :meth:`TeleopClient.states` (the oldest are dropped) [messages]."""
DEFAULT_TWIST_RATE_HZ = 50.0
"""How often a twist stream resends its twist [Hz]; the server's deadman expires after 0.2 s."""


class TeleopClientError(Exception):
    """Base of the client's errors."""


class ServerRefusedError(TeleopClientError):
    """The server sent an ``error`` message; ``code`` is an :class:`ErrorCode`, ``message`` its reason."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code
        self.message = message


class UnauthorizedError(ServerRefusedError):
    """The operator role needs the right token (the server closed the connection)."""


class OperatorTakenError(ServerRefusedError):
    """Another operator is connected (the server kept this client as an observer)."""


class CommandRefusedError(ServerRefusedError):
    """A command was refused (``jump``, ``unreachable``, ``too_fast``, ``held``, ``cannot_resume``…)."""


class ConnectionLostError(TeleopClientError):
    """The WebSocket closed (for an operator, the Virtual Robot holds)."""


class TeleopClient:
    """One connection; build it with :meth:`connect`."""

    def __init__(self, ws: ClientConnection, welcome: Welcome) -> None:
        self._ws = ws
        self.welcome = welcome
        """The server's welcome: the role granted, the cell, the periods and the caps."""
        self.last_state: StateMessage | None = None
        self._states: asyncio.Queue[StateMessage] = asyncio.Queue(maxsize=STATE_BUFFER)
        self._state_seen = asyncio.Event()
        self._errors: list[ErrorMessage] = []
        self._closed: BaseException | None = None
        self._reader = asyncio.create_task(self._read(), name="teleop-client-reader")

    # ------------------------------------------------------------------ connecting

    @classmethod
    @asynccontextmanager
    async def connect(
        cls,
        address: str,
        *,
        role: Literal["operator", "observer"] = "operator",
        token: str | None = None,
        allow_observer: bool = False,
        timeout_s: float = 5.0,
    ) -> AsyncIterator[TeleopClient]:
        """Connect to ``address`` (``host:port`` or a ``ws://`` URL), say hello, yield the client, close it.

        Raises :class:`UnauthorizedError`, :class:`OperatorTakenError` (operator asked, another one is on, and
        not ``allow_observer``), :class:`ConnectionLostError`, or TimeoutError after ``timeout_s`` [s]."""
        url = address if address.startswith(("ws://", "wss://")) else f"ws://{address}/ws/teleop"
        ws = await asyncio.wait_for(websockets.connect(url), timeout_s)
        try:
            hello: dict[str, Any] = {"type": "hello", "role": role}
            if token is not None:
                hello["token"] = token
            await ws.send(json.dumps(hello))
            welcome = await asyncio.wait_for(cls._read_welcome(ws, allow_observer=allow_observer), timeout_s)
        except BaseException:
            await ws.close()
            raise
        client = cls(ws, welcome)
        try:
            yield client
        finally:
            await client.close()

    @staticmethod
    async def _read_welcome(ws: ClientConnection, *, allow_observer: bool) -> Welcome:
        while True:
            try:
                data = json.loads(await ws.recv())
            except websockets.ConnectionClosed as e:
                raise ConnectionLostError(f"closed before the welcome: {e}") from None
            if data.get("type") == "welcome":
                return Welcome.model_validate(data)
            if data.get("type") == "error":
                err = ErrorMessage.model_validate(data)
                if err.code == ErrorCode.UNAUTHORIZED:
                    raise UnauthorizedError(err.code, err.message)
                if err.code == ErrorCode.OPERATOR_TAKEN:
                    if allow_observer:
                        continue  # the welcome (role observer) follows
                    raise OperatorTakenError(err.code, err.message)
                raise ServerRefusedError(err.code, err.message)

    async def close(self) -> None:
        """Close the connection (an operator's closing holds the Virtual Robot)."""
        self._reader.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await self._reader
        await self._ws.close()

    async def __aenter__(self) -> TeleopClient:
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.close()

    # ------------------------------------------------------------------ reading

    async def _read(self) -> None:
        try:
            async for text in self._ws:
                data = json.loads(text)
                kind = data.get("type")
                if kind == "state":
                    state = StateMessage.model_validate(data)
                    self.last_state = state
                    if self._states.full():
                        self._states.get_nowait()
                    self._states.put_nowait(state)
                    self._state_seen.set()
                elif kind == "error":
                    self._errors.append(ErrorMessage.model_validate(data))
                    self._state_seen.set()  # wakes a waiter, which raises it
            self._closed = ConnectionLostError("the server closed the connection")
        except websockets.ConnectionClosed as e:
            self._closed = ConnectionLostError(f"connection lost: {e}")
        except Exception as e:  # a message that is not the protocol: the connection is unusable
            logger.exception("teleop client: unreadable message")
            self._closed = ConnectionLostError(f"unreadable message from the server: {e}")
        finally:
            self._state_seen.set()

    def raise_pending(self) -> None:
        """Raise the oldest refusal not raised yet (:class:`CommandRefusedError`), or the lost connection."""
        if self._errors:
            err = self._errors.pop(0)
            raise CommandRefusedError(err.code, err.message)
        if self._closed is not None:
            raise self._closed

    async def next_state(self, timeout_s: float = 2.0) -> StateMessage:
        """The next state message (buffered ones first); raises a pending refusal first."""
        end = time.monotonic() + timeout_s
        while True:
            self.raise_pending()
            with contextlib.suppress(asyncio.QueueEmpty):
                return self._states.get_nowait()
            self._state_seen.clear()
            remaining = end - time.monotonic()
            if remaining <= 0.0:
                raise TimeoutError(f"no state within {timeout_s} s")
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._state_seen.wait(), remaining)

    async def fresh_state(self, timeout_s: float = 2.0) -> StateMessage:
        """The first state sent after this call (the buffered ones are dropped)."""
        self._drop_buffered_states()
        return await self.next_state(timeout_s)

    async def states(self, timeout_s: float = 2.0) -> AsyncIterator[StateMessage]:
        """Every state as it comes (typed); ends with an exception on a refusal or a lost connection."""
        while True:
            yield await self.next_state(timeout_s)

    # ------------------------------------------------------------------ commands

    async def _send(self, message: dict[str, Any], *, check: bool = True) -> None:
        if check:  # the twist stream's task does not: a refusal is for the caller to see
            self.raise_pending()
        try:
            await self._ws.send(json.dumps(message))
        except websockets.ConnectionClosed as e:
            raise ConnectionLostError(f"connection lost: {e}") from None

    async def pose(self, position: Sequence[float], orientation_wxyz: Sequence[float]) -> None:
        """Absolute target of the object in the world: position [m], unit quaternion w x y z."""
        orientation = [float(x) for x in orientation_wxyz]
        await self._send({"type": "pose", "position": [float(x) for x in position], "orientation": orientation})

    async def twist(self, linear: Sequence[float], angular: Sequence[float]) -> None:
        """One twist (world frame, [m/s], [rad/s]); it expires after ``welcome.twist_timeout_s``: see
        :meth:`twist_stream` for a fed deadman."""
        await self._send(
            {"type": "twist", "linear": [float(x) for x in linear], "angular": [float(x) for x in angular]}
        )

    @asynccontextmanager
    async def twist_stream(self, rate_hz: float = DEFAULT_TWIST_RATE_HZ) -> AsyncIterator[TwistStream]:
        """Resend the current twist every 1/rate_hz s while the block runs (zero at first and at the end)."""
        if not rate_hz * self.welcome.twist_timeout_s > 2.0:
            raise ValueError(f"rate_hz {rate_hz} would let the deadman ({self.welcome.twist_timeout_s} s) expire")
        stream = TwistStream()
        task = asyncio.create_task(self._feed(stream, 1.0 / rate_hz), name="teleop-twist-stream")
        try:
            yield stream
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, TeleopClientError):
                await task
            with contextlib.suppress(TeleopClientError):
                await self._send({"type": "twist", "linear": [0.0] * 3, "angular": [0.0] * 3})

    async def _feed(self, stream: TwistStream, period_s: float) -> None:
        next_s = time.monotonic()
        while True:
            msg = {"type": "twist", "linear": list(stream.linear), "angular": list(stream.angular)}
            await self._send(msg, check=False)
            next_s += period_s
            await asyncio.sleep(max(0.0, next_s - time.monotonic()))

    async def hold(self, timeout_s: float = 2.0) -> StateMessage:
        """Hold the Virtual Robot; return the first state that shows it held."""
        self._drop_buffered_states()
        await self._send({"type": "hold"})
        return await self._until(lambda s: s.held, timeout_s)

    async def resume(self, timeout_s: float = 2.0, *, wait: bool = True) -> StateMessage | None:
        """Release a hold; return the first state not held, or raise the refusal (``cannot_resume``).
        ``wait=False``: send it and return None (a refusal is raised by a later call)."""
        self._drop_buffered_states()
        # commands refused because of the hold this resume ends (a twist stream's, typically) are answered by it
        self._errors = [e for e in self._errors if e.code != ErrorCode.HELD]
        await self._send({"type": "resume"})
        if not wait:
            return None
        return await self._until(lambda s: not s.held, timeout_s)

    def _drop_buffered_states(self) -> None:
        """States from before a command cannot show it."""
        while not self._states.empty():
            self._states.get_nowait()

    async def _until(self, condition: Callable[[StateMessage], bool], timeout_s: float) -> StateMessage:
        end = time.monotonic() + timeout_s
        while True:
            state = await self.next_state(max(0.01, end - time.monotonic()))
            if condition(state):
                return state
            if time.monotonic() > end:
                raise TimeoutError(f"the state did not change within {timeout_s} s")


class TwistStream:
    """The twist a :meth:`TeleopClient.twist_stream` keeps sending; :meth:`set` changes it."""

    def __init__(self) -> None:
        self.linear: tuple[float, float, float] = (0.0, 0.0, 0.0)
        """[m/s], world frame."""
        self.angular: tuple[float, float, float] = (0.0, 0.0, 0.0)
        """[rad/s], world frame, about the object's origin."""

    def set(self, linear: Sequence[float], angular: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        lx, ly, lz = (float(x) for x in linear)
        ax, ay, az = (float(x) for x in angular)
        self.linear = (lx, ly, lz)
        self.angular = (ax, ay, az)

    def stop(self) -> None:
        """Zero twist (the stream keeps the deadman fed: the target stands still, not held)."""
        self.set((0.0, 0.0, 0.0))


__all__ = [
    "CommandRefusedError",
    "ConnectionLostError",
    "OperatorTakenError",
    "ServerRefusedError",
    "TeleopClient",
    "TeleopClientError",
    "TwistStream",
    "UnauthorizedError",
]
