"""Built-in operator trajectories (``vrobot serve --demo pipe|inspection``)."""

from server.demo.demo_player import DEMOS, DemoPlayer

__all__ = ["DEMOS", "DemoPlayer"]
