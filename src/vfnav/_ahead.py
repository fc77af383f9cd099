"""Compiling ahead in a second process, so that a first run on a cold cache uses both cores.

numba compiles on one thread, holding a process-wide lock, so a run that finds numba's cache
empty compiles its kernels one after the other on one core. Kernels that do not call each
other can be compiled at the same time in two processes, and numba's cache is how one hands
its work to the other: a kernel compiled and cached by the second process is loaded, not
compiled, when the first one needs it.

A *share* is a named list of steps, each compiling a fixed set of kernels with the signatures
the run will ask for (:data:`SHARES`; the signatures are declared beside the kernels, and a
test checks them against what a real cold compile asks for, so a stale one fails a test
rather than silently compiling twice). :class:`Ahead` starts ``python -m vfnav._ahead SHARE``,
which compiles the steps in order and prints each one's label when it is in the cache; the
caller compiles its own share meanwhile, then waits for the label of the step it needs next
(:meth:`Ahead.wait_for`) and for the whole share before it needs the rest. The child only
compiles, writes numba's cache and exits; it reads nothing but its share's name, which must be
one of :data:`SHARES`. When it fails or is stopped, the caller compiles what it needs itself,
as without it: nothing but time depends on it.

``VFNAV_COMPILE_AHEAD=0`` in the environment turns it off (to measure a cold start without it).
"""

from __future__ import annotations

import importlib
import os
import select
import subprocess
import sys
import time
from typing import Any

__all__ = ["SHARES", "Ahead", "enabled", "is_cached", "main"]

#: The shares a child can compile: name -> (module, function of no argument returning the
#: steps, a list of ``(label, compile)`` with ``compile()`` taking no argument).
SHARES: dict[str, tuple[str, str]] = {
    "quad-named-search": ("vfnav.control._quad_fast", "search_share"),
}

#: The longest wait for a child (s): far above a cold compile of any share on a loaded
#: 2-core machine (about 15 s idle); past it the child is stopped and the caller compiles.
WAIT_LIMIT = 600.0


def enabled() -> bool:
    """Whether compiling ahead is on: ``VFNAV_COMPILE_AHEAD`` is not ``0``, numba's cache can
    carry the work (JIT on), and the child's pipe can be polled (POSIX; ``select`` takes only
    sockets on Windows)."""
    from numba import config

    return (os.environ.get("VFNAV_COMPILE_AHEAD", "1") != "0" and not config.DISABLE_JIT
            and os.name == "posix")


def is_cached(dispatcher: Any, sig: tuple) -> bool:
    """Whether numba's cache holds ``dispatcher`` compiled for the argument types ``sig``.

    Looks the signature up in the dispatcher's cache index, as numba itself does before it
    compiles (``Dispatcher._cache``, numba's own attribute). When the lookup itself fails the
    answer is True: nothing is started, and the run compiles as without this module.
    """
    try:
        if tuple(sig) in dispatcher.overloads:
            return True
        return dispatcher._cache.load_overload(tuple(sig), dispatcher.targetctx) is not None
    except Exception:  # noqa: BLE001 - a lookup that fails must not stop a run
        return True


class Ahead:
    """A child process compiling one share of kernels into numba's cache.

    Parameters
    ----------
    share : str
        A key of :data:`SHARES`.
    """

    def __init__(self, share: str) -> None:
        if share not in SHARES:
            raise ValueError(f"share must be one of {sorted(SHARES)}, got {share!r}")
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        env = dict(os.environ)
        # The child imports this very vfnav (a source checkout on PYTHONPATH included).
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        self.done: list[str] = []
        self._partial = b""
        self._proc: subprocess.Popen | None = subprocess.Popen(
            [sys.executable, "-m", "vfnav._ahead", share], env=env, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)

    @property
    def running(self) -> bool:
        """Whether the child is still compiling."""
        return self._proc is not None and self._proc.poll() is None

    def wait_for(self, label: str, limit: float = WAIT_LIMIT) -> bool:
        """Wait until the child has cached the step ``label`` (at most ``limit`` s; then it is
        stopped).

        Returns
        -------
        bool
            Whether that step is in the cache (False: the child ended or was stopped first).
        """
        deadline = time.monotonic() + limit
        while label not in self.done:
            if self._proc is None or self._proc.stdout is None:
                return False
            left = deadline - time.monotonic()
            fd = self._proc.stdout.fileno()
            if not (left > 0 and select.select([fd], [], [], left)[0]):
                self.stop()
                return False
            chunk = os.read(fd, 4096)     # unbuffered: select sees every line not yet read
            if not chunk:                 # the child ended
                self.wait(limit=max(left, 1.0))
                return label in self.done
            self._take(chunk)
        return True

    def _take(self, chunk: bytes) -> None:
        """Record the labels of the complete lines in ``chunk`` (after what came before)."""
        *lines, self._partial = (self._partial + chunk).split(b"\n")
        self.done += [line.decode().strip() for line in lines if line.strip()]

    def wait(self, limit: float = WAIT_LIMIT) -> bool:
        """Wait for the child to end (at most ``limit`` s; then it is stopped).

        Returns
        -------
        bool
            Whether it compiled its share (exit code 0).
        """
        if self._proc is None:
            return False
        try:
            out, _ = self._proc.communicate(timeout=limit)
        except subprocess.TimeoutExpired:
            self.stop()
            return False
        self._take(out + b"\n")
        rc = self._proc.returncode
        self._close()
        return rc == 0

    def stop(self) -> None:
        """Stop the child if it still runs (its partial work is lost, the cache stays valid:
        numba writes each entry whole)."""
        if self._proc is not None and self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        self._close()

    def _close(self) -> None:
        if self._proc is not None and self._proc.stdout is not None:
            self._proc.stdout.close()
        self._proc = None


def main(argv: list[str] | None = None) -> int:
    """The child: compile the share named by the one argument; exit code 0 when done."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or args[0] not in SHARES:
        print(f"usage: python -m vfnav._ahead {{{','.join(sorted(SHARES))}}}", file=sys.stderr)
        return 2
    module, name = SHARES[args[0]]
    for label, step in getattr(importlib.import_module(module), name)():
        t0 = time.perf_counter()
        step()
        print(label, flush=True)
        print(f"{label}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)   # when run by hand
    return 0


if __name__ == "__main__":
    sys.exit(main())
