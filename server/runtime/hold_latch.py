"""The Virtual Robot's one hold latch: any reason latches it, only a resume releases it."""

from __future__ import annotations


class HoldLatch:
    """Held or not, and why (the first reason since the last release is kept).

    The service owns one and shares it with its operator target (:class:`~server.teleop.operator_target.
    OperatorTarget`), so both refuse motion from the same latch; the cell controller is told of each hold and
    resume (it lives in the core and keeps its own reason for the handover).
    """

    def __init__(self) -> None:
        self._reason: str | None = None

    @property
    def held(self) -> bool:
        return self._reason is not None

    @property
    def reason(self) -> str | None:
        """Why it is held (None when it is not)."""
        return self._reason

    def latch(self, reason: str) -> bool:
        """Hold for ``reason``; True when this latched it (it was released), False when it was already held."""
        if self._reason is not None:
            return False
        self._reason = reason
        return True

    def release(self) -> None:
        self._reason = None
