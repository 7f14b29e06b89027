"""Take the startup heap out of Python's cyclic garbage collector (``gc.freeze``) once a process is up.

The service and its selection worker import pinocchio, coal, numba, FastAPI and pydantic and build the arm
models and the scene: over 100,000 objects (120,000 for the selection core alone) that live as long as the
process, and every full (generation 2) collection walks all of them. Under issue 13's load (50 observers, 20
REST clients, a shared 2-core host) one took 100 ms in the running service (five 18 ms command deadlines
missed at once) and 80–460 ms in the worker (a selection answer late by that much). After
:func:`freeze_startup_heap` a collection walks only the objects created since; in the same load run the
service had no collection over 3 ms.

Call it once, at the end of a long-lived process's start-up, never in a process that builds services again
and again (the tests): an object frozen and later dropped is never collected if it is part of a cycle.
"""

from __future__ import annotations

import gc
import logging

logger = logging.getLogger(__name__)


def freeze_startup_heap(process: str) -> int:
    """Collect the garbage of start-up, then freeze every object left (they are never scanned again); return
    how many objects are frozen. ``process``: for the log line."""
    gc.collect()
    gc.freeze()
    frozen = gc.get_freeze_count()
    logger.info("%s: %d start-up objects frozen out of the garbage collector", process, frozen)
    return frozen


__all__ = ["freeze_startup_heap"]
