"""Kernel arguments of one type: C-contiguous, writable arrays (for :mod:`robots.compiled` kernels).

numba compiles a kernel once per argument type, and a read-only or a non-contiguous array is another type
than the writable C-contiguous one the module's warm-up passes: a cached capsule array (read-only by design)
would compile, or load from the disk cache, a second machine-code version in the middle of a selection
cycle or a command tick (milliseconds). Every kernel argument goes through :func:`as_kernel_array`,
:func:`as_kernel_indices` or :func:`as_kernel_bools`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def as_kernel_array(x: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``x`` as a C-contiguous, writable float64 array, copied only when it is not one already (a read-only
    array is copied: the kernels never write their inputs, the type is the point)."""
    a: npt.NDArray[np.float64] = np.ascontiguousarray(x, dtype=np.float64)
    return a if a.flags.writeable else a.copy()


def as_kernel_indices(x: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """``x`` as a C-contiguous, writable int64 array (see :func:`as_kernel_array`)."""
    a: npt.NDArray[np.int64] = np.ascontiguousarray(x, dtype=np.int64)
    return a if a.flags.writeable else a.copy()


def as_kernel_bools(x: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """``x`` as a C-contiguous, writable bool array (see :func:`as_kernel_array`)."""
    a: npt.NDArray[np.bool_] = np.ascontiguousarray(x, dtype=np.bool_)
    return a if a.flags.writeable else a.copy()
