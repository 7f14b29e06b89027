"""No selection cycle or command tick of the service compiles a kernel: the start-up warm-up covers them all.

A numba kernel called with an argument of another type or layout (read-only, non-contiguous, int32…) than its
warm-up's compiles or loads one more machine-code version inside that call: seconds on a first run, tens of
milliseconds from the cache, either way a missed deadline. The service is run here with the selection in a
thread of this process (so its kernels are this process's) through a whole handover of each demo.
"""

from __future__ import annotations

import itertools
import time

import pytest

from config.loader import load_cell
from robots.compiled import compiled_signatures, warm_up
from server.app import create_app
from server.http_server import serve_in_thread
from server.runtime.core import build_core


@pytest.mark.slow
@pytest.mark.parametrize("demo", ["pipe", "inspection"])
def test_the_service_compiles_nothing_after_its_warm_up(demo: str) -> None:
    cell = load_cell(demo)
    build_core(cell)  # imports every kernel module and warms them up, as the service's start-up does
    warm_up()
    before = compiled_signatures()
    assert len(before) >= 10, "the kernels are registered"
    app = create_app(cell, token="t", demo=demo, selection_worker=False)
    service = app.state.service
    with serve_in_thread(app, ready=lambda: bool(service._tasks)):
        actives: list[str] = []
        phases: set[str] = set()
        end = time.monotonic() + 60.0
        while time.monotonic() < end:  # until a handover has gone through every phase and back to none
            state = service.last_state
            if state:
                actives.append(state["active"])
                phases.add(state["transfer"]["phase"])
            transfers = sum(1 for a, b in itertools.pairwise(actives) if a != b)
            if transfers >= 1 and state["transfer"]["phase"] == "none" and len(phases) >= 4:
                break
            time.sleep(0.05)
    assert transfers >= 1, f"no handover within 60 s (phases seen: {sorted(phases)})"
    after = compiled_signatures()
    grown = {name: (before.get(name, 0), n) for name, n in after.items() if n > before.get(name, 0)}
    assert not grown, f"compiled during the service's cycles (versions before, after): {grown}"
