"""Cost of the formula-curve interpreter (vfnav.curves._expression.eval_tape).

Measures, in one process: the interpreter on the knot (5.2) for r and its first three
derivatives at one parameter, called from a compiled loop as the closest-point kernels will
call it; the same knot written by hand in a compiled function (the floor an interpreter is
measured against); and the numpy path per parameter on a large batch. Prints nanoseconds per
evaluation (best of repeats). Not a test: no timed assertions.

Run: ``PYTHONPATH=src python benchmarks/bench_expression.py``
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from vfnav.curves import Expression
from vfnav.curves import _expression as ex

KNOT = ["sin(s) + 2*sin(2*s)", "cos(s) - 2*cos(2*s)", "-sin(3*s)"]


@njit(cache=True)
def _knot_by_hand(s, out):
    for i in range(s.shape[0]):
        x = s[i]
        sn, cs = math.sin(x), math.cos(x)
        sn2, cs2 = math.sin(2 * x), math.cos(2 * x)
        sn3, cs3 = math.sin(3 * x), math.cos(3 * x)
        o = out[i]
        o[0, 0], o[0, 1], o[0, 2] = sn + 2 * sn2, cs - 2 * cs2, -sn3
        o[1, 0], o[1, 1], o[1, 2] = cs + 4 * cs2, -sn + 4 * sn2, -3 * cs3
        o[2, 0], o[2, 1], o[2, 2] = -sn - 8 * sn2, -cs + 8 * cs2, 9 * sn3
        o[3, 0], o[3, 1], o[3, 2] = -cs - 16 * cs2, sn - 16 * sn2, 27 * cs3


def _best(fn, repeats=7):
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    t0 = time.perf_counter()
    curve = Expression(KNOT, (0, "2*pi"), closed=True)
    tape = curve.tape
    build = time.perf_counter() - t0
    m = 100_000
    s = np.linspace(0.0, 2 * np.pi, m)
    out = np.zeros((m, 6, 3))
    work = tape.scratch()
    arrays = (tape.ops, tape.args, tape.need, tape.consts, tape.outputs)
    t0 = time.perf_counter()
    ex.eval_tape_batch(*arrays, s[:4], 0.0, ex.kinds_mask(3), work, out[:4])
    first = time.perf_counter() - t0
    _knot_by_hand(s[:4], out[:4])
    n_instr = tape.n_slots - tape.consts.size - 2
    print(f"knot tape: {tape.n_slots} slots ({tape.consts.size} constants, {n_instr} "
          f"instructions); curve built in {build * 1e3:.0f} ms, first call {first * 1e3:.0f} ms")
    for order in range(4):
        mask = ex.kinds_mask(order)
        dt = _best(lambda mask=mask: ex.eval_tape_batch(*arrays, s, 0.0, mask, work, out))
        print(f"eval_tape, order {order}: {dt / m * 1e9:7.1f} ns per evaluation")
    dt = _best(lambda: _knot_by_hand(s, out))
    print(f"by hand,   order 3: {dt / m * 1e9:7.1f} ns per evaluation")
    dt = _best(lambda: curve.formulas.evaluate(s, 0.0, range(4)), repeats=3)
    print(f"numpy path, order 3: {dt / m * 1e9:7.1f} ns per parameter (batch of {m})")


if __name__ == "__main__":
    main()
