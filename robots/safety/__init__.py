"""The command guard in front of every backend: limits, speeds and every margin of the scene."""

from robots.safety.command_guard import CommandGuard, GuardVerdict

__all__ = ["CommandGuard", "GuardVerdict"]
