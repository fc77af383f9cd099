"""Drop numba's cached kernels of vfnav when any of vfnav's sources changed.

numba keys a cached kernel on the modification stamp of the file that defines it, not on the
files of the functions it calls: a kernel of ``field/_fast.py`` that inlines a curve formula
of ``curves/_kernels.py`` stays cached after that formula changed, and then computes with the
old code (seen as NaN velocities after an update of a source checkout). This module keeps a
digest of every vfnav source file beside the cache and, when it differs, removes vfnav's own
cache files (``*.nbi``, ``*.nbc`` in its ``__pycache__`` folders) before any kernel loads.
Where those folders cannot be written, numba caches elsewhere and nothing is done.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: Name of the digest file in the package's top ``__pycache__`` folder.
DIGEST_NAME = "vfnav-sources.sha256"


def source_digest(package: Path) -> str:
    """SHA-256 over the relative paths and contents of the package's ``.py`` files."""
    h = hashlib.sha256()
    for f in sorted(package.rglob("*.py")):
        h.update(f.relative_to(package).as_posix().encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def refresh(package: Path) -> int:
    """Remove the package's numba cache files if its sources changed since they were written.

    Parameters
    ----------
    package : Path
        The package folder.

    Returns
    -------
    int
        Number of cache files removed (0 when the digest matched or nothing could be done).
    """
    try:
        digest = source_digest(package)
        top = package / "__pycache__"
        stamp = top / DIGEST_NAME
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return 0
        removed = 0
        for cache in package.rglob("__pycache__"):
            for f in (*cache.glob("*.nbi"), *cache.glob("*.nbc")):
                f.unlink(missing_ok=True)
                removed += 1
        top.mkdir(exist_ok=True)
        tmp = stamp.with_suffix(".tmp")
        tmp.write_text(digest + "\n")
        tmp.replace(stamp)
        return removed
    except OSError:
        return 0       # a read-only install: numba's cache is not beside the sources
