"""A pneumatic parallel gripper modelled by its open and close times.

A pneumatic gripper on a CS8 is a valve on a digital output; most have no position sensor, so the only honest
state is "the valve was switched at t, the stroke takes close_time_s". The simulated arm uses this model, and so
does the val3 backend until a cell wires a real output (see the README, "Grippers on a real cell").
"""

from __future__ import annotations

import time
from collections.abc import Callable

from server.backends.arm_backend import Gripper, GripperState


class TimedGripper(Gripper):
    """Gripper whose state follows the commanded valve state after the stroke time [s]."""

    def __init__(
        self,
        *,
        close_time_s: float,
        open_time_s: float,
        closed: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._close_time_s = close_time_s
        self._open_time_s = open_time_s
        self._clock = clock
        self._commanded_closed = closed
        self._switched_at_s = -float("inf")
        self.frozen = False
        """Test switch: a frozen gripper never finishes its stroke (a stuck valve or jaw)."""

    async def set_closed(self, closed: bool) -> None:
        if closed != self._commanded_closed:
            self._commanded_closed = closed
            self._switched_at_s = self._clock()

    @property
    def commanded_closed(self) -> bool:
        return self._commanded_closed

    @property
    def state(self) -> GripperState:
        elapsed = self._clock() - self._switched_at_s
        stroke = self._close_time_s if self._commanded_closed else self._open_time_s
        if self.frozen or elapsed < stroke:
            return GripperState.CLOSING if self._commanded_closed else GripperState.OPENING
        return GripperState.CLOSED if self._commanded_closed else GripperState.OPEN
