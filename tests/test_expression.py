"""Tests of the formula curves (vfnav.curves.Expression and vfnav.curves._expression).

Oracles: the same curves written here in numpy with derivatives worked out by hand (the knot
(5.2), a circle, an ellipse, the rotating saddle (5.6) and a 4-D curve), central finite
differences of the formulas' own values as an independent check of every symbolic derivative,
the compiled tape against the numpy path, and the field of the equivalent
:class:`vfnav.curves.Parametric`. Hostile strings must be refused by the library's
:class:`FormulaError` only.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vfnav import VectorField, curves
from vfnav.curves import Expression, FormulaError, Parametric
from vfnav.curves import _expression as ex

TWO_PI = 2.0 * np.pi

#: Formulas against the hand-written numpy curves, relative to the largest norm of each kind
#: on the grid: both sides evaluate the same elementary functions in a slightly different
#: order of operations, so they differ by a few ulps (1e-15); 1e-12 is the issue's bar.
ORACLE_RTOL = 1e-12
#: Symbolic derivatives against central differences of step h = 1e-5 of the next lower kind:
#: truncation h^2 |f'''| / 6 ~ 1e-10 and rounding eps |f| / h ~ 1e-11, relative to the size
#: of the values; 1e-7 leaves a margin of 1000.
FD_RTOL = 1e-7
FD_STEP = 1e-5
#: Compiled tape against the numpy path, relative to each kind's largest norm: the same tree
#: in the same order; only libm and numpy's vectorized sin/exp/... differ, by an ulp or two.
TAPE_RTOL = 1e-12
#: Field velocities of the formula curve against the equivalent Parametric, the
#: architecture's bar for two paths of the same maths (1e-9).
FIELD_ATOL = 1e-9


# ------------------------------------------------------------------------------ oracles
def _close(got, want, rtol, what=""):
    """Assert |got - want| <= rtol * (largest row norm of want, at least 1)."""
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape, what
    scale = max(1.0, float(np.max(np.linalg.norm(want.reshape(-1, want.shape[-1]), axis=-1))))
    err = float(np.max(np.abs(got - want))) if got.size else 0.0
    assert err <= rtol * scale, f"{what}: error {err:.3g} > {rtol:g} * {scale:.3g}"


def knot(s, t, k=1.3, z0=0.5):
    """The knot (5.2) and its derivatives in s (static)."""
    sn, cs = np.sin(s), np.cos(s)
    sn2, cs2, sn3, cs3 = np.sin(2 * s), np.cos(2 * s), np.sin(3 * s), np.cos(3 * s)
    z = np.zeros_like(s)
    return [
        np.c_[k * (sn + 2 * sn2), k * (cs - 2 * cs2), z0 - k * sn3],
        np.c_[k * (cs + 4 * cs2), k * (-sn + 4 * sn2), -3 * k * cs3],
        np.c_[k * (-sn - 8 * sn2), k * (-cs + 8 * cs2), 9 * k * sn3],
        np.c_[k * (-cs - 16 * cs2), k * (sn - 16 * sn2), 27 * k * cs3],
        np.c_[z, z, z], np.c_[z, z, z],
    ]


def circle(s, t, R=2.5):
    c, n = np.cos(s), np.sin(s)
    z = np.zeros_like(s)
    return [np.c_[R * c, R * n], np.c_[-R * n, R * c], np.c_[-R * c, -R * n],
            np.c_[R * n, -R * c], np.c_[z, z], np.c_[z, z]]


def ellipse(s, t, a=3.0, b=1.2, x0=0.4):
    c, n = np.cos(s), np.sin(s)
    z = np.zeros_like(s)
    return [np.c_[x0 + a * c, b * n], np.c_[-a * n, b * c], np.c_[-a * c, -b * n],
            np.c_[a * n, -b * c], np.c_[z, z], np.c_[z, z]]


SADDLE = {"c1": 5.0, "c2": 4.0, "c3": 3.5, "w1": 0.3, "w2": 0.7, "h0": 7.0}


def saddle(s, t, c1=5.0, c2=4.0, c3=3.5, w1=0.3, w2=0.7, h0=7.0):
    """Rotating saddle (5.6): R_z(w1 t) [c1 cos s, c2 sin s, h0 + c3 cos(w2 t) cos^2 s]."""
    th = w1 * t
    C, dC = c3 * np.cos(w2 * t), -c3 * w2 * np.sin(w2 * t)
    q = [  # d^k q / ds^k
        (c1 * np.cos(s), c2 * np.sin(s), h0 + C * np.cos(s) ** 2),
        (-c1 * np.sin(s), c2 * np.cos(s), -C * np.sin(2 * s)),
        (-c1 * np.cos(s), -c2 * np.sin(s), -2 * C * np.cos(2 * s)),
        (c1 * np.sin(s), -c2 * np.cos(s), 4 * C * np.sin(2 * s)),
    ]
    ct, st_ = np.cos(th), np.sin(th)

    def rot(x, y, z):
        return np.c_[ct * x - st_ * y, st_ * x + ct * y, z]

    def rot_dt(x, y, z):  # w1 dR_z/dtheta [x, y], and the z part given
        return np.c_[w1 * (-st_ * x - ct * y), w1 * (ct * x - st_ * y), z]

    out = [rot(*qk) for qk in q]
    out.append(rot_dt(q[0][0], q[0][1], dC * np.cos(s) ** 2))
    out.append(rot_dt(q[1][0], q[1][1], -dC * np.sin(2 * s)))
    return out


def four_d(s, t):
    """[cosh(s/2), tanh(s), s^3/3, exp(-s)] and its derivatives."""
    th, sech2 = np.tanh(s), 1.0 / np.cosh(s) ** 2
    ch, sh, ex_ = np.cosh(0.5 * s), np.sinh(0.5 * s), np.exp(-s)
    z = np.zeros_like(s)
    return [
        np.c_[ch, th, s**3 / 3, ex_],
        np.c_[0.5 * sh, sech2, s**2, -ex_],
        np.c_[0.25 * ch, -2 * th * sech2, 2 * s, ex_],
        np.c_[0.125 * sh, -2 * sech2**2 + 4 * th**2 * sech2, 2 + z, -ex_],
        np.c_[z, z, z, z], np.c_[z, z, z, z],
    ]


# name: (coords, interval, closed, params, oracle, times)
CASES = {
    "knot": (["k*(sin(s) + 2*sin(2*s))", "k*(cos(s) - 2*cos(2*s))", "z0 - k*sin(3*s)"],
             (0, "2*pi"), True, {"k": 1.3, "z0": 0.5}, knot, (0.0,)),
    "circle": (["R*cos(s)", "R*sin(s)"], (0, "2*pi"), True, {"R": 2.5}, circle, (0.0,)),
    "ellipse": (["x0 + a*cos(s)", "b*sin(s)"], ("-pi", "pi"), True,
                {"a": 3.0, "b": 1.2, "x0": 0.4}, ellipse, (0.0,)),
    "saddle": (["cos(w1*t)*c1*cos(s) - sin(w1*t)*c2*sin(s)",
                "sin(w1*t)*c1*cos(s) + cos(w1*t)*c2*sin(s)",
                "h0 + c3*cos(w2*t)*cos(s)^2"], (0, "2*pi"), True, SADDLE, saddle,
               (0.0, 0.8, 3.7)),
    "4d": (["cosh(s/2)", "tanh(s)", "s^3/3", "exp(-s)"], (-1.0, 1.5), False, None, four_d,
           (0.0,)),
}

#: Every function of the grammar, away from its non-smooth and singular points on (0.1, 1.4).
ZOO = ["sin(s) + tan(0.3*s) - t*s^2 + 1/(1 + s)",
       "cos(s + 0.3*t)*exp(0.2*s) + sqrt(2 + s) + pow(1.5 + s, 2.5) + s^s",
       "log(3 + s) + atan2(s, 2 - t) + hypot(s, 1 + t) + abs(s - 2)",
       "sinh(0.5*s) + cosh(0.3*s)*tanh(s) + min(s^2, s + 5) + max(2*s, -s) + 2^(s*t)"]


def formulas(name):
    coords, _, _, params, _, _ = CASES[name]
    return ex.CurveFormulas(coords, params)


# ------------------------------------------------------------------------------ formulas
@pytest.mark.parametrize("name", list(CASES))
def test_formulas_match_hand_written_curves(name):
    coords, interval, closed, params, oracle, times = CASES[name]
    c = Expression(coords, interval, closed, params)
    s = np.linspace(c.interval[0], c.interval[1], 301)
    for t in times:
        want = oracle(s, t)
        got = c.formulas.evaluate(s, t, range(6))
        for k in range(6):
            _close(got[k], want[k], ORACLE_RTOL, f"{name} {ex.KINDS[k]} at t = {t}")
        # the Curve protocol gives the same
        for k, d in enumerate(c.derivatives(s, t, 3)):
            _close(d, want[k], ORACLE_RTOL, f"{name} derivatives()[{k}]")
        _close(c.dr_dt(s, t), want[4], ORACLE_RTOL, f"{name} dr_dt")
        _close(c.d2r_dsdt(s, t), want[5], ORACLE_RTOL, f"{name} d2r_dsdt")
    assert c.time_varying == (name == "saddle")
    assert c.dim == len(coords)


@pytest.mark.parametrize("coords", [CASES[n][0] for n in CASES] + [ZOO], ids=list(CASES) + ["zoo"])
def test_symbolic_derivatives_match_finite_differences(coords):
    params = next((c[3] for c in CASES.values() if c[0] == coords), None)
    f = ex.CurveFormulas(coords, params)
    s = np.linspace(0.1, 1.4, 41)
    h = FD_STEP
    for t in (0.0, 0.6):
        vals = f.evaluate(s, t, range(6))
        plus, minus = f.evaluate(s + h, t, range(4)), f.evaluate(s - h, t, range(4))
        for k in range(1, 4):
            fd = (plus[k - 1] - minus[k - 1]) / (2 * h)
            _close(vals[k], fd, FD_RTOL, f"{ex.KINDS[k]} at t = {t}")
        tp, tm = f.evaluate(s, t + h, (0, 1)), f.evaluate(s, t - h, (0, 1))
        _close(vals[4], (tp[0] - tm[0]) / (2 * h), FD_RTOL, "dr/dt")
        _close(vals[5], (tp[1] - tm[1]) / (2 * h), FD_RTOL, "d2r/dsdt")


def test_time_derivatives_vanish_on_static_curves():
    f = formulas("knot")
    assert not f.time_varying
    assert all(n.op == "const" and n.value == 0.0 for k in (4, 5) for n in f.trees[k])
    assert ex.CurveFormulas(["t*0 + cos(s)", "sin(s)"]).time_varying is False  # t*0 is 0
    assert ex.CurveFormulas(["cos(s)", "sin(s)*(1 + 0.1*t)"]).time_varying is True


def test_grammar_precedence_and_constants():
    def value(text, s=0.7):
        return float(ex.CurveFormulas([text, "s"]).evaluate(np.array([s]), 0.0, (0,))[0][0, 0])

    s = 0.7
    assert value("-s^2") == -(s**2)
    assert value("2^-1") == 0.5
    assert value("2^3^2") == 2.0**9  # right-associative
    assert value("2**3**2") == 2.0**9
    assert value("-2**2") == -4.0
    assert value("8/2/2") == 2.0  # left-associative
    assert value("1 - 2 - 3") == -4.0
    assert value("1e-3 + .5 + 2. + 1E2") == 1e-3 + 0.5 + 2.0 + 100.0
    assert value("pi*e") == math.pi * math.e
    assert value("+s") == s
    assert value("atan2(1, -1)") == math.atan2(1, -1)
    assert value("min(s, 0.2) + max(s, 0.2)") == 0.2 + s
    assert ex.parse_constant("2*pi") == 2 * math.pi
    assert ex.parse_constant(3) == 3.0
    assert ex.parse_constant("a^2", {"a": 3}) == 9.0


def test_simplification_keeps_derivative_trees_small():
    f = formulas("knot")
    assert [str(n) for n in f.trees[1]] == [
        "1.3*(cos(s) + 4.0*cos(2.0*s))", "1.3*(4.0*sin(2.0*s) - sin(s))",
        "-3.9000000000000004*cos(3.0*s)"]
    assert [str(n) for n in f.trees[3]][2] == "35.1*cos(3.0*s)"
    # sin(ks) and cos(ks) are one node each, shared by every kind and coordinate: 6 calls,
    # 12 constants, s, t and the sums and products of 4 kinds of 3 coordinates
    assert sum(op in (ex.OPCODES["sin"], ex.OPCODES["cos"]) for op in f.tape.ops) == 6
    assert f.tape.n_slots <= 51
    g = ex.CurveFormulas(["s - s + 0*cos(s) + 1*s", "(s^1)^0 + s*1 - (-s)"])
    assert [str(n) for n in g.trees[0]] == ["s", "1.0 + s + s"]
    assert [str(n) for n in g.trees[2]] == ["0.0", "0.0"]


def test_rendered_trees_parse_back_to_the_same_values():
    s = np.linspace(0.1, 1.4, 17)
    for coords in [CASES[n][0] for n in CASES] + [ZOO]:
        params = next((c[3] for c in CASES.values() if c[0] == coords), None)
        f = ex.CurveFormulas(coords, params)
        g = ex.CurveFormulas([str(n) for n in f.trees[0]])
        for t in (0.0, 0.5):
            _close(g.evaluate(s, t, (0,))[0], f.evaluate(s, t, (0,))[0], 1e-13, "round trip")


def test_nonsmooth_functions_have_one_sided_derivatives():
    f = ex.CurveFormulas(["abs(s)", "min(s, 0.5) + max(s, 0.2)"])
    s = np.array([-0.5, 0.0, 0.3, 0.5, 0.8])
    _, d1, d2 = f.evaluate(s, 0.0, (0, 1, 2))
    np.testing.assert_array_equal(d1[:, 0], [-1.0, 0.0, 1.0, 1.0, 1.0])  # sign; 0 at the kink
    np.testing.assert_array_equal(d1[:, 1], [1.0, 1.0, 2.0, 2.0, 1.0])  # min picks s at s=0.5
    np.testing.assert_array_equal(d2, 0.0)
    assert f.smooth is False and formulas("knot").smooth is True


# ------------------------------------------------------------------------------ tape
@pytest.mark.parametrize("coords", [CASES[n][0] for n in CASES] + [ZOO], ids=list(CASES) + ["zoo"])
def test_compiled_tape_matches_numpy_path(coords):
    params = next((c[3] for c in CASES.values() if c[0] == coords), None)
    f = ex.CurveFormulas(coords, params)
    tape = f.tape
    s = np.linspace(0.1, 1.4, 57)
    for t in (0.0, 1.3):
        want = np.stack(f.evaluate(s, t, range(6)), axis=1)  # (m, 6, dim)
        got = np.full((s.size, 6, f.dim), np.nan)
        ex.eval_tape_batch(tape.ops, tape.args, tape.need, tape.consts, tape.outputs, s, t,
                           ex.ALL_KINDS, tape.scratch(), got)
        for k in range(6):
            _close(got[:, k], want[:, k], TAPE_RTOL, f"{ex.KINDS[k]} at t = {t}")
        _close(tape.evaluate(s[3], t), want[3], TAPE_RTOL, "Tape.evaluate")


def test_tape_computes_only_the_kinds_asked_for():
    tape = formulas("saddle").tape
    assert tape.ops.dtype == np.int64 and tape.args.shape == (tape.n_slots, 4)
    assert tape.consts[0] == 0.0 and tape.outputs.shape == (6, 3)
    assert not tape.ops.flags.writeable
    out = np.full((6, 3), np.nan)
    ex.eval_tape(tape.ops, tape.args, tape.need, tape.consts, tape.outputs, 0.4, 1.0,
                 ex.kinds_mask(1, time=True), tape.scratch(), out)
    assert np.isfinite(out[[0, 1, 4, 5]]).all() and np.isnan(out[[2, 3]]).all()
    full = tape.evaluate(0.4, 1.0)
    np.testing.assert_array_equal(out[[0, 1, 4, 5]], full[[0, 1, 4, 5]])
    assert ex.kinds_mask(3) == 0b1111 and ex.kinds_mask(0, time=True) == 0b110001


def test_tape_agrees_with_numpy_on_domain_edges():
    """NaN and infinities fall where numpy puts them (log, sqrt, division, powers)."""
    f = ex.CurveFormulas(["s^0.5", "(-2)^s", "log(s)", "1/s", "s^(-1)", "sqrt(s)", "atan2(s, -s)",
                          "min(s, 0)", "abs(s)", "hypot(s, s)"])
    for s in (-1.0, -0.0, 0.0, 0.5):
        with np.errstate(all="ignore"):
            want = np.concatenate(f.evaluate(np.array([s]), 0.0, range(6)))
        got = f.tape.evaluate(s, 0.0)
        np.testing.assert_array_equal(got, want)


# ------------------------------------------------------------------------------ refusals
HOSTILE = [
    "__import__('os').system('x')", "().__class__", "s.real", "s[0]", "lambda: 1",
    "[x for x in s]", "'a'", '"a"', "eval('1')", "open('f')", "1;2", "a=1", "sin", "sin()",
    "sin(s, s)", "atan2(s)", "hypot(s, s, s)", "pow(s)", "max(s)", "(s", "s)", "((s)", ")(",
    "1e999", "-1e999", "log(-1)", "log(0)", "1/0", "exp(1000)", "sqrt(-1)",
    "\u0455in(s)", "s\u00a0+ 1", "\uff11 + s", "s\u200b", "\U0001d460", "s \u2212 1",
    "s @ s", "s if s else 1", "__builtins__", "os", "import os", "s == 1", "s < 1", "s % 2",
    "s // 2", "~s", "s & 1", "not s", "s and 1", "{}", "b'x'", "f'{s}'", "\\x41", "# s", "s,",
    ",s", "2s", "1.2.3", "1e", "1e+", "", "   ", "inf", "nan", "True", "None", "pi()", "s()",
    "sin(s)(s)", "globals()", "getattr(s, 'x')", "print(s)", "exec('x')", "compile",
    "breakpoint()", "\x00", "s\n;", "$s", "`s`", "s ? 1 : 2", "*s", "s*", "s^", "s +", "(,)",
    "sin(,)", "sin(s,)", "--" * 40 + "s", "s" + "^s" * 70, "sin(" * 70 + "s" + ")" * 70,
    "(" * 65 + "s" + ")" * 65, "(" * 100_000 + "s" + ")" * 100_000, "s" * 1_000_000,
    "x", "k", "S", "Sin(s)", "sin (s) s",
]


@pytest.mark.parametrize("text", HOSTILE, ids=[repr(h[:24]) for h in HOSTILE])
def test_hostile_formulas_are_refused_with_a_column(text):
    assert len(HOSTILE) >= 30
    with pytest.raises(FormulaError) as info:
        Expression(["cos(s)", text], (0, "2*pi"), closed=True)
    err = info.value
    assert type(err) is FormulaError and isinstance(err, ValueError)
    msg = str(err)
    assert msg.startswith("coords[1]: ") and f"at column {err.column}" in msg
    assert err.coordinate == 1 and err.label == "coords[1]" and err.reason
    assert 1 <= err.column <= max(len(text), ex.MAX_LENGTH) + 1
    assert msg.splitlines()[-1].strip() == "^"  # the caret line
    assert len(msg) < 400  # a window of the formula, not the whole of a 1 MB string


def test_refusals_point_at_the_offending_column():
    cases = {
        "s + os.system(1)": (5, "unknown name 'os'"), "s.real": (2, "'.'"),
        "sin(s, s)": (1, "sin takes 1 argument, got 2"), "2*(s": (3, "unclosed '('"),
        "s)": (2, "unbalanced ')'"), "1 + 1e999": (5, "not finite"), "log(-1)": (1, "nan"),
        "s s": (3, "missing operator"), "": (1, "empty formula"), "\u0455": (1, "U+0455"),
        "s +": (4, "ends where an operand"), "sin": (1, "must be called"),
        "(" * 65 + "s" + ")" * 65: (65, "deeper than 64"), "-" * 70 + "s": (65, "deeper"),
    }
    for text, (col, words) in cases.items():
        with pytest.raises(FormulaError) as info:
            ex.CurveFormulas(["s", text])
        assert info.value.column == col, (text, str(info.value))
        assert words in str(info.value), str(info.value)
    with pytest.raises(FormulaError, match="coords\\[0\\]: unknown name 'os' at column 1") as info:
        ex.CurveFormulas(["os", "s"])
    back = pickle.loads(pickle.dumps(info.value))  # errors cross process boundaries (campaigns)
    assert str(back) == str(info.value) and back.column == 1 and back.coordinate == 0


def test_depth_is_checked_in_a_loop_before_any_recursion(monkeypatch):
    # Lift the length limit to reach the depth check with 100 000 parentheses: the tokenizer
    # stops at the 65th, without recursion.
    monkeypatch.setattr(ex, "MAX_LENGTH", 10**7)
    with pytest.raises(FormulaError, match="deeper than 64") as info:
        ex.parse_formula("(" * 100_000 + "s" + ")" * 100_000)
    assert info.value.column == 65
    with pytest.raises(FormulaError, match="deeper than 64"):
        ex.parse_formula("-" * 100_000 + "s")
    with pytest.raises(FormulaError, match="deeper than 64"):
        ex.parse_formula("s" + "^s" * 100_000)


def test_long_flat_formulas_need_no_recursion():
    """A 2000-character sum or product is a deep tree: every stage walks it in a loop."""
    text = "+".join(["s"] * 1000)[:ex.MAX_LENGTH - 1].rstrip("+")
    n = text.count("s")
    f = ex.CurveFormulas([text, "*".join(["cos(s)"] * 250)[:1999].rstrip("*cos(")])
    vals = f.evaluate(np.array([0.3]), 0.0, range(4))
    assert vals[0][0, 0] == pytest.approx(n * 0.3, rel=1e-12)  # summation rounding
    assert vals[1][0, 0] == pytest.approx(n, rel=1e-12)
    assert len(str(f.trees[0][0])) > 100
    # the third derivative of a 250-factor product, written out, would be ~1e9 characters
    assert len(str(f.trees[3][1])) <= 20_000 + 3 and len(repr(f.trees[3][1])) < 100
    assert f.evaluate(0.3, 0.0, (0,))[0].shape == (2,)  # a 0-d s gives one point
    got = f.tape.evaluate(0.3, 0.0)
    _close(got[:4], np.concatenate(vals), TAPE_RTOL, "long formula")
    with pytest.raises(FormulaError, match="longer than the limit of 2000"):
        ex.CurveFormulas(["s" + "+s" * 1000, "s"])


# Tokens of the grammar mixed with hostile characters, and free unicode text.
_PIECES = list("st0123456789.eE+-*/^(),  _[]'\";=@:{}!<>%&|~#\\$?\n") + [
    "sin", "cos", "atan2", "hypot", "min", "log", "sqrt", "pi", "**", "__import__", "lambda",
    "os", "a", "1e308", "1e-320", "\u0455", "\u00a0", "\uff11", "(s)", "(t)"]


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.lists(st.sampled_from(_PIECES), max_size=40).map("".join),
                 st.text(max_size=60)))
def test_random_text_only_raises_formula_error(text):
    try:
        node = ex.parse_formula(text, {"a": 2.0})
    except FormulaError as err:
        assert f"at column {err.column}" in str(err)
        return
    assert isinstance(node, ex.Node)
    f = ex.CurveFormulas([text, "s"], {"a": 2.0})  # derivatives and both paths run
    with np.errstate(all="ignore"):
        vals = f.evaluate(np.array([0.3, 1.7]), 0.5, range(6))
    assert vals[0].shape == (2, 2)
    f.tape.evaluate(0.3, 0.5)


def test_params_are_checked():
    with pytest.raises(ValueError, match="params\\['a'\\]"):
        ex.CurveFormulas(["a*s", "s"], {"a": float("nan")})
    with pytest.raises(ValueError, match="redefine"):
        ex.CurveFormulas(["s", "s"], {"sin": 1.0})
    with pytest.raises(ValueError, match="identifier"):
        ex.CurveFormulas(["s", "s"], {"a b": 1.0})
    with pytest.raises(ValueError, match="real number"):
        ex.CurveFormulas(["s", "s"], {"a": "1"})
    with pytest.raises(ValueError, match="real number"):
        ex.CurveFormulas(["s", "s"], {"a": True})
    with pytest.raises(TypeError, match="params"):
        ex.CurveFormulas(["s", "s"], [("a", 1.0)])
    with pytest.raises(TypeError, match="coords"):
        ex.CurveFormulas("s, s")
    with pytest.raises(TypeError, match="coords\\[1\\]"):
        ex.CurveFormulas(["s", ["s"]])
    with pytest.raises(ValueError, match="at least 2"):
        ex.CurveFormulas(["s"])


# ------------------------------------------------------------------------------ curve checks
def test_interval_ends_may_be_constant_formulas():
    c = Expression(["cos(s)", "sin(s)"], ("-w*pi", "w*pi"), closed=True, params={"w": 1.0})
    assert c.interval == (-math.pi, math.pi)
    with pytest.raises(FormulaError, match="interval\\[1\\]: 's' is not allowed here"):
        Expression(["cos(s)", "sin(s)"], (0, "2*s"), closed=True)
    with pytest.raises(ValueError, match="start < end"):
        Expression(["cos(s)", "sin(s)"], ("pi", 0), closed=False)


def test_stationary_points_are_refused_naming_s():
    with pytest.raises(ValueError, match="regular curve.*at s = 0"):
        Expression(["s^2", "s^3"], (-1, 1), closed=False)
    # the cusp at s = 0 lies between grid parameters here
    with pytest.raises(ValueError, match="stationary near s = -?[0-9.e-]*"):
        Expression(["s^2", "s^3"], (-1, 1.3), closed=False)
    with pytest.raises(ValueError, match="non-zero length"):
        Expression(["1", "2*pi"], (0, 1), closed=False)


def test_closed_curves_must_be_periodic():
    with pytest.raises(ValueError, match="coords\\[1\\].*periodic.*s = 6.2832"):
        Expression(["cos(s)", "sin(s)"], (0, 6.2832), closed=True)
    with pytest.raises(ValueError, match="periodic"):
        Expression(["s", "sin(s)"], (0, "2*pi"), closed=True)
    # r closes but dr/ds does not
    with pytest.raises(ValueError, match="coords\\[1\\].*periodic.*dr/ds"):
        Expression(["cos(s)", "sin(s) + s*(2*pi - s)"], (0, "2*pi"), closed=True)
    Expression(["cos(s)", "sin(s) + s*(2*pi - s)"], (0, "2*pi"), closed=False)


def test_non_finite_values_are_refused_naming_coordinate_and_s():
    with pytest.raises(ValueError, match="coords\\[1\\].*finite.*at s = 0.4"):
        Expression(["s", "log(abs(s - 0.5) - 0.1)"], (0, 1), closed=False)  # NaN window
    with pytest.raises(ValueError, match="coords\\[1\\].*r = -inf at s = 0.0 "):
        Expression(["s", "log(s)"], (0, 1), closed=False)
    with pytest.raises(ValueError, match="coords\\[0\\].*dr/ds = inf at s = 0.0 "):
        Expression(["sqrt(s)", "s"], (0, 1), closed=False)
    with pytest.raises(ValueError, match="coords\\[1\\].*at s = 0.0 "):
        Expression(["s", "log(s - 10)"], (0, 1), closed=False)


# ------------------------------------------------------------------------------ field
def _parametric(name):
    _, interval, closed, _, oracle, _ = CASES[name]
    iv = (0.0, TWO_PI) if name != "4d" else (-1.0, 1.5)
    if name == "saddle":
        return Parametric(lambda s, t: oracle(s, t)[0], iv, closed,
                          dr=lambda s, t: oracle(s, t)[1], d2r=lambda s, t: oracle(s, t)[2],
                          d3r=lambda s, t: oracle(s, t)[3], dr_dt=lambda s, t: oracle(s, t)[4],
                          time_varying=True)
    return Parametric(lambda s: oracle(s, 0.0)[0], iv, closed,
                      dr=lambda s: oracle(s, 0.0)[1], d2r=lambda s: oracle(s, 0.0)[2],
                      d3r=lambda s: oracle(s, 0.0)[3], time_varying=False)


# the oracle is a Python callable numba cannot compile: its NotCompiledWarning is expected here
@pytest.mark.filterwarnings("ignore::vfnav.curves.NotCompiledWarning")
@pytest.mark.parametrize("name", ["knot", "ellipse", "saddle", "4d"])
def test_field_equals_the_field_of_the_equivalent_parametric(name):
    coords, interval, closed, params, _, times = CASES[name]
    # speed 4: above the saddle's fastest point, |w1| 5 = 1.5 plus its bobbing (Assumption 3)
    a = VectorField(Expression(coords, interval, closed, params), speed=4.0)
    b = VectorField(_parametric(name), speed=4.0)
    rng = np.random.default_rng(7)
    dim = len(coords)
    P = rng.normal(scale=3.0, size=(40, dim))
    if dim == 3:
        P[:, 2] += 4.0 if name == "saddle" else 0.5
    for t in times:
        np.testing.assert_allclose(a.velocity(P, t=t), b.velocity(P, t=t), rtol=0,
                                   atol=FIELD_ATOL)


def test_expression_exposes_its_trees_and_tape():
    c = curves.Expression(["2*cos(s)", "1.2*sin(s)"], interval=(0, 2 * np.pi), closed=True)
    assert c.coords == ("2*cos(s)", "1.2*sin(s)")
    assert c.formulas.trees[0][0].op == "mul" and c.tape is c.formulas.tape
    assert dict(c.params) == {}
    with pytest.raises(AttributeError):
        c.tape = None
    with pytest.raises(TypeError):
        c.params["a"] = 1.0
    assert "Expression(['2*cos(s)'" in repr(c)
