"""numba, when it is installed: the compiled kernels' decorators, with plain-Python stand-ins.

numba is the optional ``fast`` extra. Without it every kernel decorated here runs as ordinary
Python on scalars and small arrays: correct, but about a thousand times slower. Code that has
a numpy path of its own checks :data:`HAVE_NUMBA` and uses the compiled kernels only with it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

try:
    from numba import njit, prange, set_parallel_chunksize

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - numba is the optional "fast" extra
    HAVE_NUMBA = False

    def set_parallel_chunksize(size: int) -> int:
        """Stand-in without numba: no effect."""
        return 0

    def njit(*args, **kwargs):
        """Stand-in for :func:`numba.njit` without numba: the plain Python function."""
        if len(args) == 1 and callable(args[0]) and not kwargs:
            return args[0]
        return lambda f: f

    prange = range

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


__all__ = ["HAVE_NUMBA", "PARALLEL_CHUNK", "njit", "prange", "run_parallel"]
