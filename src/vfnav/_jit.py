"""numba's decorator for the compiled kernels, and batches spread over a thread pool.

numba is a core dependency: the closest-point searches, the field kernels and the quadcopter
step are compiled with it.

Every kernel is compiled with ``cache=True`` and lazily, on its first call (or, for a kernel
with an explicit signature, when the code that decorates it first runs), so that a process
compiles only what it calls and a second process loads it from numba's cache. Batches run on
threads through :func:`run_rows` over a serial ``nogil=True`` kernel, not through
``parallel=True`` variants: a parallel kernel is a second compilation of the same code, and
numba's parallel pipeline compiles several times slower than a serial one.

A constant passed from compiled code to a compiled function (``f(0, True)``, or a global or
closure tuple such as a dimension tag ``(0, 0, 0)``) is typed as a *literal* and makes numba
compile a specialization of the callee for that value; the same function called from Python
or with a variable gets another. Callers of a large shared kernel therefore pass plain types:
``np.int64(0)``, ``np.bool_(True)`` and :func:`plain_tag`, so that it compiles once.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import config, njit, types
from numba.extending import overload

#: Tasks per thread of a batch in :func:`run_rows`: threads take the next task as they finish
#: (dynamic scheduling), so that on a shared machine a slowed thread leaves its work to the
#: others, while a task stays long enough that the pool's hand-off (tens of us) is negligible.
TASKS_PER_THREAD = 4

_POOL: ThreadPoolExecutor | None = None
_POOL_LOCK = threading.Lock()


def threads() -> int:
    """The number of threads a batch uses: numba's (``NUMBA_NUM_THREADS``, all cores by
    default)."""
    return max(1, int(config.NUMBA_NUM_THREADS))


def _pool() -> ThreadPoolExecutor:
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            _POOL = ThreadPoolExecutor(max_workers=threads(), thread_name_prefix="vfnav")
        return _POOL


def run_rows(call: Callable[[int, int], int], m: int, min_rows: int) -> int:
    """Run ``call(r0, r1)`` over the rows ``[0, m)`` in blocks on a thread pool.

    ``call`` runs a serial ``nogil=True`` kernel on the rows ``[r0, r1)`` (writing only their
    outputs) and returns a status code; blocks run in parallel because the kernel releases
    the GIL. Blocks have at least ``min_rows`` rows, and there are at most
    :data:`TASKS_PER_THREAD` per thread.

    Parameters
    ----------
    call : callable
        ``call(r0, r1) -> int``.
    m : int
        Number of rows.
    min_rows : int
        Smallest block.

    Returns
    -------
    int
        0 when every block returned 0, else the first nonzero status (in row order).
    """
    n_threads = threads()
    n_tasks = min(max(1, m // max(1, min_rows)), TASKS_PER_THREAD * n_threads)
    if n_tasks <= 1 or n_threads == 1:
        return call(0, m)
    bounds = [m * k // n_tasks for k in range(n_tasks + 1)]
    futures = [_pool().submit(call, bounds[k], bounds[k + 1]) for k in range(n_tasks)]
    status = [f.result() for f in futures]
    for s in status:
        if s:
            return s
    return 0


def plain_tag(tag: tuple) -> tuple:
    """A dimension tag (``n`` zeros, the dimension as a compile-time constant) with plain
    ``int64`` entries: in compiled code a global or closure tag is a tuple of literals, which
    would make every kernel it is passed to compile once more (see the module docstring).

    Parameters
    ----------
    tag : tuple of int
        ``n`` zeros.

    Returns
    -------
    tuple of int
        ``n`` zeros typed ``int64``.
    """
    return tuple(0 for _ in tag)


@overload(plain_tag)
def _plain_tag(tag):  # no annotations: numba compares these parameters with the implementation's
    n = tag.count if isinstance(tag, types.UniTuple) else len(tag.types)
    if n == 1:
        return lambda tag: (np.int64(0),)
    if n == 2:
        return lambda tag: (np.int64(0), np.int64(0))
    if n == 3:
        return lambda tag: (np.int64(0), np.int64(0), np.int64(0))
    return lambda tag: tag  # no compiled caller makes a literal tag of this length


__all__ = ["TASKS_PER_THREAD", "njit", "plain_tag", "run_rows", "threads"]
