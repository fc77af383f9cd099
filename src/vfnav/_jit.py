"""numba's decorators for the compiled kernels, and the parallel call with dynamic scheduling.

numba is a core dependency: the closest-point searches, the field kernels and the quadcopter
step are compiled with it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from numba import njit, prange, set_parallel_chunksize

#: Iterations of a parallel loop that a thread takes at a time in :func:`run_parallel`:
#: threads take the next ones as they finish (dynamic scheduling) instead of half the loop
#: each, so that on a shared machine a slowed thread leaves its work to the other.
PARALLEL_CHUNK = 4


def run_parallel(kernel: Callable[..., Any], *args: Any) -> Any:
    """Call a ``parallel=True`` kernel with dynamic scheduling of its ``prange`` loop.

    numba's chunk size is set for the call only (set inside a kernel it would stop numba
    from caching the kernel), and restored after.

    Parameters
    ----------
    kernel : callable
        The compiled kernel.
    *args
        Its arguments.

    Returns
    -------
    object
        What the kernel returns.
    """
    previous = set_parallel_chunksize(PARALLEL_CHUNK)
    try:
        return kernel(*args)
    finally:
        set_parallel_chunksize(previous)


__all__ = ["PARALLEL_CHUNK", "njit", "prange", "run_parallel"]
