"""Live graphs of the selection indices per arm over the last 30 s: RJ (Eq. 2), Φ (Eq. 8), CR (Eq. 10),
Reval (Eq. 11) and Q (Eq. 12), one uPlot each, transfers marked.

:class:`IndexHistory` is the data (a time window fed once per ``state`` message); :class:`IndexGraphs`
draws it.
A transfer is marked at the cycle where the transfer phase leaves ``none`` or the active arm changes: a point
of the ``transfer`` series at the top of the plot (NaN elsewhere, which uPlot leaves blank).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import viser
import viser.uplot

Array = npt.NDArray[np.float64]

INDICES = ("RJ", "Phi", "CR", "Reval", "Q")
"""State-message keys of the graphed indices."""
TITLES = {
    "RJ": "RJ joint limits (Eq. 2)",
    "Phi": "Φ dexterity (Eq. 8)",
    "CR": "CR collision risk (Eq. 10)",
    "Reval": "Reval (Eq. 11)",
    "Q": "Q decision (Eq. 12)",
}
WINDOW_S = 30.0
Y_RANGES = {"RJ": (0.0, 1.0), "Phi": (0.0, 0.4), "CR": (0.0, 1.0), "Reval": (0.0, 0.4), "Q": (-0.2, 1.4)}
"""Fixed y ranges: the indices live in [0, 1], Φ (and so Reval = RJ·Φ·CR) in about [0, 0.3] (README: Φ is a
fraction of the arm's best speed); Q = k·(A·Reval + B·dReval/dt) can leave [0, 1] a little. Fixed,
because uPlot's automatic range turns NaN when a series is all gaps (no transfer marks yet), and then
nothing is drawn."""


class IndexHistory:
    """The last ``window_s`` [s] of indices per robot, from ``state`` messages (docs/teleop-protocol.md)."""

    def __init__(self, robot_ids: Sequence[str], *, window_s: float = WINDOW_S) -> None:
        if window_s <= 0.0:
            raise ValueError("window_s must be positive")
        self.robot_ids = tuple(robot_ids)
        self.window_s = window_s
        self._rows: deque[tuple[float, dict[str, dict[str, float]], bool]] = deque()
        self._last_cycle: int | None = None
        self._last_active: str | None = None
        self._last_phase = "none"

    def push(self, state: Mapping[str, Any]) -> bool:
        """Add one state message; a repeated or older ``cycle`` is ignored (returns False)."""
        cycle = int(state["cycle"])
        if self._last_cycle is not None and cycle <= self._last_cycle:
            return False
        self._last_cycle = cycle
        t = float(state["time"])
        values: dict[str, dict[str, float]] = {}
        for robot in state.get("robots", ()):
            values[robot["id"]] = {
                k: (float(v) if (v := robot.get(k)) is not None else float("nan")) for k in INDICES
            }
        phase = str((state.get("transfer") or {}).get("phase", "none"))
        active = state.get("active")
        transfer = (phase != "none" and self._last_phase == "none") or (
            self._last_active is not None and active is not None and active != self._last_active
        )
        self._last_phase = phase
        self._last_active = active
        self._rows.append((t, values, transfer))
        while self._rows and self._rows[0][0] < t - self.window_s:
            self._rows.popleft()
        return True

    def __len__(self) -> int:
        return len(self._rows)

    def series(self, index: str) -> tuple[Array, ...]:
        """uPlot data for ``index``: (t relative to now [s] (n,), one (n,) per robot, transfer marks (n,))."""
        if index not in INDICES:
            raise KeyError(index)
        n = len(self._rows)
        t = np.fromiter((r[0] for r in self._rows), dtype=np.float64, count=n)
        t_rel = t - (t[-1] if n else 0.0)
        per_robot = [
            np.fromiter((r[1].get(rid, {}).get(index, np.nan) for r in self._rows), dtype=np.float64, count=n)
            for rid in self.robot_ids
        ]
        finite = [a[np.isfinite(a)] for a in per_robot]
        top = min(max([1.0, *[float(a.max()) for a in finite if a.size]]), Y_RANGES[index][1])
        marks = np.array([top if r[2] else np.nan for r in self._rows], dtype=np.float64)
        return (t_rel, *per_robot, marks)

    def transfer_times(self) -> Array:
        """Times [s] (absolute, as in the state messages) of the transfers in the window."""
        return np.array([r[0] for r in self._rows if r[2]], dtype=np.float64)


def _rgb_hex(c: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*c)


class IndexGraphs:
    """One uPlot per index in a GUI folder; :meth:`update` assigns new data (created once)."""

    def __init__(
        self,
        gui: viser.GuiApi,
        history: IndexHistory,
        colors: Mapping[str, tuple[int, int, int]],
    ) -> None:
        self.history = history
        series = (
            viser.uplot.Series(label="t [s]"),
            *(
                viser.uplot.Series(label=rid, stroke=_rgb_hex(colors.get(rid, (128, 128, 128))), width=2)
                for rid in history.robot_ids
            ),
            viser.uplot.Series(
                label="transfer",
                stroke="#d62728",
                width=0,
                points={"show": True, "size": 9, "fill": "#d62728"},
            ),
        )
        self._plots: dict[str, Any] = {}
        with gui.add_folder("Indices (last 30 s)"):
            for index in INDICES:
                self._plots[index] = gui.add_uplot(
                    data=history.series(index),
                    series=series,
                    title=TITLES[index],
                    scales={
                        "x": {"time": False, "range": [-history.window_s, 0.0]},
                        "y": {"auto": False, "range": list(Y_RANGES[index])},
                    },
                    aspect=2.2,
                )

    def update(self) -> None:
        for index, plot in self._plots.items():
            plot.data = self.history.series(index)
