"""numba, when it is installed: the compiled kernels' decorators, with plain-Python stand-ins.

numba is the optional ``fast`` extra. Without it every kernel decorated here runs as ordinary
Python on scalars and small arrays: correct, but about a thousand times slower. Code that has
a numpy path of its own checks :data:`HAVE_NUMBA` and uses the compiled kernels only with it.
"""

from __future__ import annotations

try:
    from numba import njit, prange

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - numba is the optional "fast" extra
    HAVE_NUMBA = False

    def njit(*args, **kwargs):
        """Stand-in for :func:`numba.njit` without numba: the plain Python function."""
        if len(args) == 1 and callable(args[0]) and not kwargs:
            return args[0]
        return lambda f: f

    prange = range

__all__ = ["HAVE_NUMBA", "njit", "prange"]
