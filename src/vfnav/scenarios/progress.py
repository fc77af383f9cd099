"""The progress bar of a scenario run, over simulated seconds (on stderr)."""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable

__all__ = ["Progress"]


class Progress:
    """A tqdm bar over simulated seconds, shared by every simulation of a scenario.

    The bar appears with the first progress report: the first control step of a run on a new
    machine compiles vfnav's numba kernels (tens of seconds, cached afterwards), and a bar
    started before it would show a meaningless rate. When that report is slow to come, a line
    says why.

    Parameters
    ----------
    total : float
        Simulated seconds of every run together, s.
    enabled : bool
        Whether to show anything.
    desc : str
        The bar's label (the scenario's name).
    """

    #: After this long (s) without a first report, say that the kernels are being compiled.
    SLOW_START = 5.0

    def __init__(self, total: float, enabled: bool, desc: str) -> None:
        self.bar = None
        self.enabled = enabled
        self.total = round(total, 3)
        self.desc = desc
        self.done = 0.0
        self._notice = None
        if enabled:
            self._notice = threading.Timer(self.SLOW_START, self._say_compiling)
            self._notice.daemon = True
            self._notice.start()

    def _say_compiling(self) -> None:
        print(f"{self.desc}: compiling vfnav's numba kernels (first run on this machine; "
              "later runs load them from the cache) ...", file=sys.stderr, flush=True)

    def _open(self) -> None:
        from tqdm import tqdm

        if self._notice is not None:
            self._notice.cancel()
        self.bar = tqdm(total=self.total, unit="sim s", file=sys.stderr, desc=self.desc,
                        dynamic_ncols=True, leave=True,
                        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s "
                                   "[{elapsed}<{remaining}]")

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
        """Fill and close the bar."""
        if self.enabled and self.bar is None:
            self._open()
        if self.bar is not None:
            self.bar.n = self.bar.total
            self.bar.refresh()
            self.bar.close()
