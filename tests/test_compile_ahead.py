"""Compiling ahead in a second process on a cold cache (vfnav._ahead; issue 18, cold start).

The command line's ``run`` of a quadcopter on a named static curve compiles the closest-point
search in a child process while it builds the curve's index and compiles the step's other
parts. What must hold: the declared signatures are the ones a real cold compile asks for (or
the work is done twice, silently), the run loads the child's kernels instead of compiling
them, its results are those of a run compiled in one process, and the child is only started
when it has work, and stopped when it is not needed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vfnav import _ahead, scenarios
from vfnav.control import _quad_fast
from vfnav.scenarios import runner
from vfnav.scenarios.loader import expand_runs
from vfnav.scenarios.progress import CompileWatch

SRC = str(Path(__file__).resolve().parents[1] / "src")

#: A CLI run in this interpreter, recording every compilation numba starts (nested ones too,
#: with their argument types) and what the parent loaded from the cache.
_RUN = r"""
import json, sys
from numba.core import event
compiled = []
class L(event.Listener):
    def on_start(self, ev):
        fn = getattr(ev.data.get("dispatcher"), "py_func", None)
        if fn is not None:
            compiled.append([fn.__qualname__, str(ev.data.get("args"))])
    def on_end(self, ev):
        pass
event.register("numba:compile", L())
from vfnav.cli import main
rc = main(["run", "quad-knot", "--quiet", "--no-animation", "--no-mcap", "--duration", "2",
           "--out", sys.argv[1]])
from vfnav.curves._kernels import closest_global
from vfnav.control import _quad_fast
stats = closest_global.stats
print(json.dumps({"rc": rc, "compiled": compiled,
                  "search_hits": sum(stats.cache_hits.values()),
                  "search_misses": sum(stats.cache_misses.values()),
                  "step_sigs": [str(tuple(sig)) for _, sig in _quad_fast.STEP_PARTS],
                  "search_sig": str(tuple(_quad_fast.SEARCH_SIG))}))
"""


def _cold_run(tmp_path: Path, name: str, ahead: bool) -> tuple[dict, Path]:
    out = tmp_path / name
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / f"numba-{name}"),
           "VFNAV_COMPILE_AHEAD": "1" if ahead else "0",
           "PYTHONPATH": os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", _RUN, str(out)], env=env,
                          capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), out


@pytest.mark.slow
def test_the_declared_signatures_are_those_a_cold_run_compiles_and_the_run_loads_them(
        tmp_path):
    one, out_one = _cold_run(tmp_path, "one-process", ahead=False)
    two, out_two = _cold_run(tmp_path, "ahead", ahead=True)
    assert one["rc"] == 0 and two["rc"] == 0
    # Without the child, the run compiles every declared signature itself: none is stale.
    asked = {tuple(c) for c in one["compiled"]}
    for (fn, _), sig in zip(_quad_fast.STEP_PARTS, one["step_sigs"], strict=True):
        assert (fn.py_func.__qualname__, sig) in asked, (fn.py_func.__qualname__, sig)
    assert ("closest_global", one["search_sig"]) in asked
    assert one["search_misses"] == 1 and one["search_hits"] == 0
    # With it, this process loads the search from the cache and never compiles it.
    assert two["search_misses"] == 0 and two["search_hits"] >= 1, two
    # The same kernels compiled in two processes or one: the same trajectory. The code is the
    # same LLVM IR either way; the bound allows last-bit differences of reordered floating
    # point operations (a few ulps of 1e1-sized states over 200 steps), far below any
    # behavioural change (mm).
    a = np.load(out_one / "timeseries.npz")
    b = np.load(out_two / "timeseries.npz")
    assert np.allclose(a["main/x"], b["main/x"], rtol=0.0, atol=1e-9)


def test_an_unknown_share_is_refused():
    with pytest.raises(ValueError, match="share must be one of"):
        _ahead.Ahead("anything")
    # The child's entry point: nothing but a listed name is accepted.
    assert _ahead.main(["os.system"]) == 2
    assert _ahead.main([]) == 2


class _Recorder:
    started: list[str] = []

    def __init__(self, share: str) -> None:
        _Recorder.started.append(share)


@pytest.fixture
def recorder(monkeypatch):
    _Recorder.started = []
    monkeypatch.setattr(_ahead, "Ahead", _Recorder)
    monkeypatch.setattr(_quad_fast, "search_compiled", lambda: False)
    monkeypatch.delenv("VFNAV_COMPILE_AHEAD", raising=False)
    return _Recorder


def _runs(name: str) -> list:
    return expand_runs(scenarios.load(name))


def test_a_child_starts_only_for_a_compiled_quadcopter_step_on_a_cold_cache(recorder,
                                                                             monkeypatch):
    assert runner._start_ahead(_runs("quad-knot")) is not None
    assert recorder.started == ["quad-named-search"]
    # Other robots, the time-varying saddle (another kernel) and a navigation field around
    # obstacles (the numpy path) start nothing.
    for name in ("diffdrive-ellipse", "integrator-open-curve", "quad-saddle", "quad-obstacles"):
        assert runner._start_ahead(_runs(name)) is None, name
    # Nor a warm cache, nor the switch.
    monkeypatch.setattr(_quad_fast, "search_compiled", lambda: True)
    assert runner._start_ahead(_runs("quad-knot")) is None
    monkeypatch.setattr(_quad_fast, "search_compiled", lambda: False)
    monkeypatch.setenv("VFNAV_COMPILE_AHEAD", "0")
    assert runner._start_ahead(_runs("quad-knot")) is None
    assert recorder.started == ["quad-named-search"]


def test_the_child_is_stopped_when_no_run_takes_the_compiled_step(monkeypatch):
    class Fake:
        stopped = False
        waited = False

        def stop(self):
            self.stopped = True

        def wait_for(self, label):
            self.waited = True

    class Built:
        field = object()      # not a VectorField: the numpy path (a navigation field, say)

    monkeypatch.setattr(_quad_fast, "compile_step_share",
                        lambda fields: pytest.fail("compiled a share nobody uses"))
    fake = Fake()
    with CompileWatch() as watch:
        runner._finish_ahead(fake, [Built()], watch)
    assert fake.stopped and not fake.waited


def test_a_real_child_stops_when_asked():
    child = _ahead.Ahead("quad-named-search")
    assert child.running
    child.stop()
    assert not child.running
    assert child.wait_for("search") is False    # it ended before caching anything


def test_labels_split_across_reads_are_put_together():
    child = _ahead.Ahead("quad-named-search")
    child.stop()
    for chunk in (b"sea", b"rch\nfield-", b"batch\n", b""):
        child._take(chunk)
    assert child.done == ["search", "field-batch"]


def test_waiting_counts_as_compile_time_and_shows_what_is_awaited():
    seen = []
    with CompileWatch(lambda w: seen.append(w.current)) as watch:
        with watch.waiting("the search, in a second process"):
            time.sleep(0.05)
    # A lower bound of the time slept (sleep never returns early): no speed is asserted.
    assert watch.seconds >= 0.05
    assert seen == ["the search, in a second process", None]
