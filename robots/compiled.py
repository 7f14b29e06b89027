"""The one way the core compiles a hot loop: numba's ``njit``, cached on disk, IEEE arithmetic, no GIL.

Why compiled code at all: a selection cycle (Eqs. 1–13 for every robot on every grasp) is a few hundred small
(6×6, 4×4, one-pose) problems. In numpy each is a handful of calls of ~3 µs overhead on arrays of a few
elements, which floors the cycle near 5.5 ms on this machine; a compiled loop runs the same formulas in
microseconds. numba compiles plain Python loops over numpy arrays, so a kernel stays readable next to the
numpy code it replaces and is tested against it.

The options, and why:
- ``cache=True``: the machine code is written next to the source (``__pycache__``), or to numba's user cache
  dir (``NUMBA_CACHE_DIR``) when the install is read-only; a process after the first loads it in milliseconds
  instead of compiling (seconds).
- ``fastmath=False``: no reassociation, no flush-to-zero: the kernels give the same IEEE results on every run,
  so recorded cycles can be compared to 1e-12.
- ``error_model="numpy"``: a division by zero gives inf/nan as in numpy instead of raising; every kernel
  checks its inputs before the loop anyway.
- ``nogil=True``: the in-thread selection mode lets the event loop run while a kernel runs.

:func:`warm_up` compiles (or loads) every kernel once, so the first selection cycle or command tick of a
service is not the one that pays for it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any, TypeVar

import numba

_log = logging.getLogger(__name__)

F = TypeVar("F", bound=Callable[..., Any])

_WARM_UPS: list[Callable[[], object]] = []
_KERNELS: list[Any] = []


def kernel(fn: F) -> F:
    """``fn`` compiled by numba with the core's options (see the module docstring)."""
    dispatcher = numba.njit(cache=True, fastmath=False, error_model="numpy", nogil=True)(fn)
    _KERNELS.append(dispatcher)
    return dispatcher  # type: ignore[return-value]


def compiled_signatures() -> dict[str, int]:
    """How many machine-code versions each kernel of the imported modules has, by ``module.name``.

    A kernel called with an argument of another type or layout than its warm-up's gets one more version,
    compiled (or loaded) during that call: a test compares this before and after the service's cycles."""
    return {f"{d.py_func.__module__}.{d.py_func.__qualname__}": len(d.signatures) for d in _KERNELS}


def register_warm_up(call: Callable[[], object]) -> None:
    """Register ``call`` (runs the module's kernels on a small valid input) for :func:`warm_up`."""
    _WARM_UPS.append(call)


def warm_up() -> float:
    """Run every registered warm-up call once (compiling or loading each kernel); returns the seconds it took.

    Only kernels of modules already imported are warmed up: import the modules first (the evaluator and the
    controller import theirs)."""
    t0 = time.perf_counter()
    for call in _WARM_UPS:
        call()
    dt = time.perf_counter() - t0
    _log.info("compiled kernels ready in %.2f s (%d modules)", dt, len(_WARM_UPS))
    return dt
