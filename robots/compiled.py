"""The one way the core compiles a hot loop: numba's ``njit``, cached on disk, IEEE arithmetic, no GIL.

Why compiled code at all: a selection cycle (Eqs. 1–13 for every robot on every grasp) is a few hundred small
(6×6, 4×4, one-pose) problems. In numpy each is a handful of calls of ~3 µs overhead on arrays of a few
elements, which floors the cycle near 5.5 ms on this machine; a compiled loop runs the same formulas in
microseconds. numba compiles plain Python loops over numpy arrays, so a kernel stays readable next to the
numpy code it replaces and is tested against it.

The options, and why:
- ``cache=True``: the machine code is written to disk and a process after the first loads it in milliseconds
  instead of compiling (seconds). numba's own cache notices an edit of a kernel's file only: not of a kernel
  in another file that it calls, nor of a module constant it reads (numba freezes globals into the machine
  code). So, unless ``NUMBA_CACHE_DIR`` is set (the Docker image sets it: its sources never change), the
  cache lives in a directory named after a hash of every source file of ``robots/``
  (``robots/__pycache__/kernels-<hash>``, or ``~/.cache/vrobot-kernels/<hash>`` when the package is
  read-only): any edit of the core compiles everything afresh, never a stale kernel. Older hash directories
  of the same tree are deleted.
- ``fastmath=False``: no reassociation, no flush-to-zero: the kernels give the same IEEE results on every run,
  so recorded cycles can be compared to 1e-12.
- ``error_model="numpy"``: a division by zero gives inf/nan as in numpy instead of raising; every kernel
  checks its inputs before the loop anyway.
- ``nogil=True``: the in-thread selection mode lets the event loop run while a kernel runs.

:func:`warm_up` compiles (or loads) every kernel once, so the first selection cycle or command tick of a
service is not the one that pays for it.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numba
import numba.core.event

_log = logging.getLogger(__name__)

_CACHE_PREFIX = "kernels-"


def _source_hash(package: Path) -> str:
    """A hash of every ``*.py`` file below ``package`` (relative path and contents), 16 hex digits."""
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        h.update(path.relative_to(package).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _use_source_keyed_cache() -> None:
    """Point numba's cache at a directory named after the core's sources (see the module docstring)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    package = Path(__file__).resolve().parent
    key = _source_hash(package)
    root = package / "__pycache__"
    if not os.access(package, os.W_OK) or (root.exists() and not os.access(root, os.W_OK)):
        root = Path.home() / ".cache" / "vrobot-kernels"
    for old in root.glob(_CACHE_PREFIX + "*") if root.is_dir() else ():
        if old.name != _CACHE_PREFIX + key:
            shutil.rmtree(old, ignore_errors=True)
    numba.config.CACHE_DIR = str(root / (_CACHE_PREFIX + key))  # type: ignore[attr-defined]  # read at @kernel


_use_source_keyed_cache()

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
    controller import theirs). From then on, a kernel that compiles another version (an argument of a type or
    layout its warm-up did not use) logs a warning: that call takes seconds, and its cycle or tick is late."""
    t0 = time.perf_counter()
    for call in _WARM_UPS:
        call()
    dt = time.perf_counter() - t0
    _log.info("compiled kernels ready in %.2f s (%d modules)", dt, len(_WARM_UPS))
    global _late_compiles_reported
    if not _late_compiles_reported:
        numba.core.event.register("numba:compile", _LateCompile())
        _late_compiles_reported = True
    return dt


class _LateCompile(numba.core.event.Listener):
    """Logs every compilation after :func:`warm_up` (numba's ``numba:compile`` event)."""

    def on_start(self, event: Any) -> None:
        d = event.data["dispatcher"]
        if not any(d is k for k in _KERNELS):  # numba's own helpers compile inside a kernel's compilation
            return
        _log.warning(
            "kernel %s.%s compiles a version for %s after the warm-up: this call is seconds late",
            d.py_func.__module__,
            d.py_func.__qualname__,
            event.data["args"],
        )

    def on_end(self, event: Any) -> None:
        pass


_late_compiles_reported = False
