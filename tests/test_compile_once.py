"""The shared compiled kernels compile once per dimension and array types (issue 18, cold start).

A constant passed from compiled code to a compiled function is typed as a literal and makes
numba compile another specialization of the callee (seconds each for the closest-point
search); :mod:`vfnav._jit` describes the rule the kernels follow. These tests run every caller
of the search that a quadcopter run on a named curve uses (the index build, the compiled
controller step, the field's one-point, batch, record and Jacobian kernels, the Python-level
search) in a fresh interpreter with an empty numba cache and count the specializations numba
compiled. Oracle: the count itself, 1, against 3 before the rule.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vfnav._jit import plain_tag, run_rows

SRC = str(Path(__file__).resolve().parents[1] / "src")


#: Run in a fresh interpreter with an empty numba cache, so that what it counts is what this
#: run compiles (callers loaded from a warm cache never touch their callees' dispatchers, and
#: other tests of the same process may have compiled other variants).
_RUN = """
import json
import numpy as np
from vfnav import VectorField, control, curves, gains, sim
from vfnav.curves import _kernels, _segments
from vfnav.field import _kernels as field_kernels

fld = VectorField(curves.named("knot"), speed=4.0, gain=gains.atan(k_f=1.0))
ctl = control.Quadcopter(fld, mass=0.5, k_v=2.0, k_beta=5.0, drag=0.05)
model = sim.Quadcopter(0.5, drag=0.05)
sim.simulate(model, ctl.policy(), model.make_state(np.array([3.0, 3.0, 1.0])), 0.02,
             dt=0.005, control_dt=0.01)
rng = np.random.default_rng(0)
fld.velocity(rng.uniform(-3, 3, 3))                          # the one-point kernel
fld.velocity(rng.uniform(-3, 3, (_segments._PARALLEL_MIN_QUERIES + 5, 3)))  # on threads
fld.evaluate(rng.uniform(-3, 3, 3))                          # the one-point record
fld.jacobian(rng.uniform(-3, 3, 3))                          # the compiled Jacobian
fld.curve.closest(rng.uniform(-3, 3, (4, 3)))                # the Python-level search
poly = curves.Polyline.from_points(rng.uniform(-1, 1, (50, 3)), closed=True)
poly.closest(rng.uniform(-1, 1, (_segments._PARALLEL_MIN_QUERIES + 5, 3)))
dim3 = [sig for sig in _segments._query_block.signatures
        if any(getattr(t, "count", None) == 3 and "int" in str(t) and "Tuple" in str(t)
               for t in sig)]
print(json.dumps({"query_block_3d": [str(s) for s in dim3],
                  "named_derivatives": [str(s) for s in _kernels._named_derivatives.signatures],
                  "named_field": [str(s) for s in field_kernels.named_field.signatures],
                  "closest_global": [str(s) for s in _kernels.closest_global.signatures]}))
"""


@pytest.mark.slow
def test_a_named_curve_run_compiles_one_search_and_one_formula_dispatch(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "PYTHONPATH": os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", _RUN], env=env, capture_output=True,
                          text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    counts = json.loads(proc.stdout.strip().splitlines()[-1])
    # one specialization each: the search, the named formulas (every derivative order and
    # every caller: the field, the record, the Jacobian, the controller step) and the field
    for name, sigs in counts.items():
        assert len(sigs) == 1, (name, sigs)


def test_plain_tag_has_plain_entries():
    from numba import njit, typeof

    tag = (0, 0, 0)

    @njit
    def tagged():
        return plain_tag(tag)

    assert tagged() == (0, 0, 0)
    assert str(tagged.nopython_signatures[0].return_type) == str(typeof((0, 0, 0)))
    assert plain_tag((0, 0)) == (0, 0)


def test_run_rows_covers_every_row_once_and_reports_the_first_failure():
    m = 1001
    hits = np.zeros(m, dtype=np.int64)

    def call(r0, r1):
        hits[r0:r1] += 1
        return 0

    assert run_rows(call, m, 16) == 0
    np.testing.assert_array_equal(hits, 1)

    def failing(r0, r1):
        return 7 if r0 <= 500 < r1 else 0

    assert run_rows(failing, m, 16) == 7
    assert run_rows(call, 3, 16) == 0  # fewer rows than a block: one call on this thread


#: Two named formulas with the same basis terms (``cos s, sin s``), evaluated in the order the
#: command line gives, against the numpy formulas; prints the largest difference.
_FORMULAS = r"""
import sys, numpy as np
from vfnav.curves._library import CURVES
from vfnav.curves import _kernels
from vfnav.curves._kernels import curve_derivatives, pack_named
worst = 0.0
for name in sys.argv[1:]:
    spec = CURVES[name]
    values = spec.values({})
    s = np.linspace(0.1, 6.0, 7)
    ref = spec.kernels["derivatives"](s, 0.0, values, 3)
    out = np.empty((4, spec.dim))
    for i, si in enumerate(s):
        curve_derivatives(spec.code, si, pack_named(spec.code, values), 3, out)
        worst = max(worst, float(np.abs(out - np.array([r[i] for r in ref])).max()))
print(worst, sum(cb.cache_hits for cb in _kernels._CALLBACKS.values()))
"""


def test_each_named_formula_callback_is_cached_apart(tmp_path):
    # The callbacks are closures of one factory: numba's cache must key them by the formula
    # they close over, or a second process would load the circle's callback for the ellipse.
    # The first process compiles and caches both, the second loads them in the other order.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "PYTHONPATH": os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")])}
    for order, hits in ((["circle", "ellipse"], 0), (["ellipse", "circle"], 2)):
        proc = subprocess.run([sys.executable, "-c", _FORMULAS, *order], env=env,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        worst, loaded = proc.stdout.strip().splitlines()[-1].split()
        # The same expressions on the same terms: only the last bits of cos/sin may differ
        # (the C library against numpy's loops), a few ulps of radius-sized values; the wrong
        # formula would be off by the ellipse's axes (0.5 and more).
        assert float(worst) < 1e-12, order
        assert int(loaded) == hits, order   # the second process loads both from the cache


#: The field's compiled queries on a 2D polyline and the knot; prints how many vfnav
#: functions numba compiled in this process (numba's compile events).
_QUERIES = r"""
import numpy as np
from numba.core import event
from vfnav import VectorField, curves
compiled = []
class L(event.Listener):
    def on_start(self, ev):
        fn = getattr(ev.data.get("dispatcher"), "py_func", None)
        if fn is not None and (fn.__module__ or "").startswith("vfnav"):
            compiled.append(fn.__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", L())
rng = np.random.default_rng(0)
s = np.linspace(0, 2 * np.pi, 100, endpoint=False)
for f in (VectorField(curves.Polyline(np.c_[np.cos(s), np.sin(s)], closed=True), speed=1.0),
          VectorField(curves.named("knot"), speed=1.0)):
    n = f.dim
    f.velocity(rng.uniform(-1, 1, n)); f.velocity(rng.uniform(-1, 1, (300, n)))
    f.jacobian(rng.uniform(-1, 1, n)); f.jacobian(rng.uniform(-1, 1, (5, n)))
    f.evaluate(rng.uniform(-1, 1, n))
print(len(compiled), sorted(set(compiled)))
"""


@pytest.mark.slow
def test_a_second_process_compiles_nothing(tmp_path):
    # numba's cache keys a closure by what it closes over: a closure over another compiled
    # function (a dispatcher, pickled with a random id) misses the cache in every new process
    # and compiles again. The second process must load every kernel the first compiled.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "PYTHONPATH": os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")])}
    counts = []
    for _ in range(2):
        proc = subprocess.run([sys.executable, "-c", _QUERIES], env=env, capture_output=True,
                              text=True, timeout=1200)
        assert proc.returncode == 0, proc.stderr[-3000:]
        counts.append(proc.stdout.strip().splitlines()[-1])
    assert not counts[0].startswith("0 "), counts[0]      # the first one did compile
    assert counts[1].startswith("0 "), counts[1]
