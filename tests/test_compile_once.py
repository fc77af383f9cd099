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
