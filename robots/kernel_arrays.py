"""The one array layout the core's kernels are compiled for: C-contiguous, writeable.

numba compiles one machine-code version per argument type, and an array's type includes its layout (C,
Fortran, strided) and whether it is read-only: a broadcast view or a frozen array handed to a kernel that
warmed up on fresh arrays would compile a second version on the spot (seconds, in a selection cycle). Kernel
wrappers pass their arrays through :func:`c_array`, which copies only when the layout or the flag differs.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def c_array(a: npt.ArrayLike, dtype: npt.DTypeLike = np.float64) -> np.ndarray:
    """``a`` as a C-contiguous, writeable array of ``dtype`` (no copy when it already is one)."""
    x = np.asarray(a, dtype=dtype)
    if x.flags.c_contiguous and x.flags.writeable:
        return x
    return np.array(x, dtype=dtype, order="C", copy=True)
