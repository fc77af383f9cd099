"""Progress of a scenario run on stderr, and the time numba spends compiling apart from it.

The first run on a machine compiles vfnav's numba kernels (cached afterwards). A
:class:`CompileWatch` listens to numba's compile events, so that time is measured exactly
and reported apart from the simulation's, and the terminal shows what is being compiled and
how many kernels are done while it happens.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["Progress", "CompileWatch"]


def _kernel_name(event: Any) -> str | None:
    """The qualified name of a vfnav function being compiled (None for numba's own)."""
    fn = getattr(event.data.get("dispatcher"), "py_func", None)
    module = getattr(fn, "__module__", "") or ""
    if not module.startswith("vfnav"):
        return None
    return f"{module.removeprefix('vfnav.')}.{fn.__qualname__}"


class CompileWatch:
    """Measures numba's compilations while it is installed (a context manager).

    Nested compilations (a kernel compiling the functions it calls) count once, in the
    outermost one.

    Parameters
    ----------
    on_change : callable, optional
        ``on_change(watch)`` after a vfnav kernel starts or ends compiling (to show progress).

    Attributes
    ----------
    seconds : float
        Wall time spent compiling, s.
    kernels : int
        vfnav kernels compiled (numba's internal specializations not counted).
    current : str or None
        The vfnav kernel being compiled now.
    """

    def __init__(self, on_change: Callable[[CompileWatch], None] | None = None) -> None:
        self.seconds = 0.0
        self.kernels = 0
        self.current: str | None = None
        self._on_change = on_change
        self._depth = 0
        self._t0 = 0.0
        self._listener: Any = None

    def __enter__(self) -> CompileWatch:
        from numba.core import event

        watch = self

        class _Listener(event.Listener):
            def on_start(self, ev: Any) -> None:
                watch._start(ev)

            def on_end(self, ev: Any) -> None:
                watch._end(ev)

        self._listener = _Listener()
        event.register("numba:compile", self._listener)
        return self

    def __exit__(self, *exc: object) -> None:
        from numba.core import event

        event.unregister("numba:compile", self._listener)

    @contextlib.contextmanager
    def waiting(self, what: str) -> Iterator[None]:
        """Count the time inside the ``with`` block as compile time (waiting for kernels
        compiled in another process).

        Parameters
        ----------
        what : str
            Shown as being compiled meanwhile.
        """
        self.current = what
        if self._on_change is not None:
            self._on_change(self)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds += time.perf_counter() - t0
            self.current = None
            if self._on_change is not None:
                self._on_change(self)

    def _start(self, ev: Any) -> None:
        if self._depth == 0:
            self._t0 = time.perf_counter()
        self._depth += 1
        name = _kernel_name(ev)
        if name is not None:
            self.current = name
            if self._on_change is not None:
                self._on_change(self)

    def _end(self, ev: Any) -> None:
        self._depth -= 1
        if self._depth == 0:
            self.seconds += time.perf_counter() - self._t0
        if _kernel_name(ev) is not None:
            self.kernels += 1
            if self._depth == 0:
                self.current = None
            if self._on_change is not None:
                self._on_change(self)


class Progress:
    """A tqdm bar over simulated seconds, shared by every simulation of a scenario.

    While numba compiles before the first control step, a counter of the kernels compiled
    (with the current one's name) stands in for the bar, whose rate would mean nothing then;
    a compilation later in the run shows in the bar's postfix.

    Parameters
    ----------
    total : float
        Simulated seconds of every run together, s.
    enabled : bool
        Whether to show anything.
    desc : str
        The bar's label (the scenario's name).
    """

    def __init__(self, total: float, enabled: bool, desc: str) -> None:
        self.bar: Any = None
        self.enabled = enabled
        self.total = round(total, 3)
        self.desc = desc
        self.done = 0.0
        self._compiling: Any = None

    def compile_changed(self, watch: CompileWatch) -> None:
        """Show the state of the compilation (the ``on_change`` of a :class:`CompileWatch`).

        Parameters
        ----------
        watch : CompileWatch
            The watch whose state changed.
        """
        if not self.enabled:
            return
        what = watch.current or "..."
        if self.bar is not None:
            self.bar.set_postfix_str(f"compiling {what}" if watch.current else "", refresh=True)
            return
        if self._compiling is None:
            from tqdm import tqdm

            print(f"{self.desc}: compiling vfnav's numba kernels (the first run on this "
                  "machine; later runs load them from the cache)", file=sys.stderr, flush=True)
            self._compiling = tqdm(desc="compiled", unit=" kernels", file=sys.stderr,
                                   dynamic_ncols=True, leave=False,
                                   bar_format="{desc} {n} kernels [{elapsed}]{postfix}")
        self._compiling.n = watch.kernels
        self._compiling.set_postfix_str(what, refresh=True)

    def _open(self) -> None:
        from tqdm import tqdm

        if self._compiling is not None:
            self._compiling.close()
            self._compiling = None
        self.bar = tqdm(total=self.total, unit="sim s", file=sys.stderr, desc=self.desc,
                        dynamic_ncols=True, leave=True,
                        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s "
                                   "[{elapsed}<{remaining}]{postfix}")

    def callback(self, duration: float) -> Callable[[float], None]:
        """A progress callback for one simulation of ``duration`` simulated seconds.

        Parameters
        ----------
        duration : float
            The simulation's duration, s.

        Returns
        -------
        callable
            ``cb(fraction)`` for :func:`vfnav.sim.simulate`'s ``progress``.
        """
        base = self.done
        self.done += duration

        def cb(frac: float) -> None:
            if self.enabled and self.bar is None:
                self._open()
            if self.bar is not None:
                self.bar.update(max(0.0, base + frac * duration - self.bar.n))

        return cb

    def close(self) -> None:
        """Fill and close the bar (if a simulation started)."""
        if self._compiling is not None and self.done == 0:
            self._compiling.close()
            self._compiling = None
        if self.enabled and self.bar is None and self.done > 0:
            self._open()
        if self.bar is not None:
            self.bar.n = self.bar.total
            self.bar.set_postfix_str("", refresh=False)
            self.bar.refresh()
            self.bar.close()
