"""The service on simulated time: :class:`SimulatedSession` (no sockets, no sleeps) and the task table's tasks."""

from server.simulation.simulated_session import SimulatedClock, SimulatedSession

__all__ = ["SimulatedClock", "SimulatedSession"]
