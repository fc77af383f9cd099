"""The shared compiled kernels compile once per dimension and array types (issue 18, cold start).

A constant passed from compiled code to a compiled function is typed as a literal and makes
numba compile another specialization of the callee (seconds each for the closest-point
search); :mod:`vfnav._jit` describes the rule the kernels follow. These tests run every caller
of the search that a quadcopter run on a named curve uses (the index build, the compiled
controller step, the field's one-point and batch kernels, the Python-level search) and count
the specializations numba holds afterwards (compiled here or loaded from its cache, both
count). Oracle: the count itself, 1, against 3 before the rule.
"""

from __future__ import annotations

import numpy as np

from vfnav import VectorField, control, curves, gains, sim
from vfnav._jit import plain_tag, run_rows
from vfnav.curves import _kernels, _segments
from vfnav.field import _kernels as field_kernels


def _signatures_of_dim(dispatcher, dim):
    """The compiled signatures of a kernel whose arguments include a dimension tag of ``dim``."""
    return [sig for sig in dispatcher.signatures
            if any(getattr(t, "count", None) == dim and "int" in str(t) and "Tuple" in str(t)
                   for t in sig)]


def test_a_named_curve_run_compiles_one_search_and_one_formula_dispatch():
    fld = VectorField(curves.named("knot"), speed=4.0, gain=gains.atan(k_f=1.0))
    ctl = control.Quadcopter(fld, mass=0.5, k_v=2.0, k_beta=5.0, drag=0.05)
    model = sim.Quadcopter(0.5, drag=0.05)
    sim.simulate(model, ctl.policy(), model.make_state(np.array([3.0, 3.0, 1.0])), 0.02,
                 dt=0.005, control_dt=0.01)
    rng = np.random.default_rng(0)
    fld.velocity(rng.uniform(-3, 3, 3))                          # the one-point kernel
    fld.velocity(rng.uniform(-3, 3, (_segments._PARALLEL_MIN_QUERIES + 5, 3)))  # on threads
    fld.curve.closest(rng.uniform(-3, 3, (4, 3)))                # the Python-level search
    poly = curves.Polyline.from_points(rng.uniform(-1, 1, (50, 3)), closed=True)
    poly.closest(rng.uniform(-1, 1, (_segments._PARALLEL_MIN_QUERIES + 5, 3)))
    assert len(_signatures_of_dim(_segments._query_block, 3)) == 1, (
        _segments._query_block.signatures)
    # The named formulas are compiled once for every derivative order and both callers.
    assert len(_kernels._named_derivatives.signatures) == 1, (
        _kernels._named_derivatives.signatures)
    assert len(field_kernels.named_field.signatures) == 1, field_kernels.named_field.signatures
    assert len(_kernels.closest_global.signatures) == 1, _kernels.closest_global.signatures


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
