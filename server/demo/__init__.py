"""Built-in operator trajectories (``vrobot serve --demo pipe|inspection``)."""
