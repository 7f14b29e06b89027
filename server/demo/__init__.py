"""Built-in operator trajectories (``vrobot serve --demo pipe|inspection``)."""

from server.demo.demo_player import DEMOS, DemoPlayer
from server.demo.demo_slot import DemoSlot

__all__ = ["DEMOS", "DemoPlayer", "DemoSlot"]
