"""The thesis' named curves as pure formulas, and the letters U, F, M, G as point sequences.

Every curve of the experiments of Rezende (2022), Chapter 5 and Figure 3.2, is a
:class:`CurveSpec` in the registry :data:`CURVES`: its parametric equation ``r(s, t)``
and the analytic derivatives a vector field needs (``dr/ds``, ``d2r/ds2``, ``d3r/ds3``,
``dr/dt`` and ``d2r/dsdt``), all vectorized over ``s`` and derived by hand.
The parameter ``s`` is the curve's own parameter (an angle), not its arc length.

:func:`letter` gives the closed planar curves of Section 5.3.1.1 (Figure 5.18): the
outlines of thick block letters, sampled with equally spaced points, as the thesis'
"sequence of 1000 points".
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numba.extending import register_jitable

from .._validation import as_count, as_finite_array, as_finite_scalar, as_positive, expected

__all__ = ["CurveSpec", "CURVES", "names", "letter", "LETTERS", "MIN_LETTER_POINTS"]

#: Signature of the raw formulas: ``(s, t, params) -> array of shape s.shape + (dim,)``,
#: with ``params`` complete (every parameter of the curve present and checked).
Formula = Callable[[np.ndarray, float, Mapping[str, float]], np.ndarray]

_TWO_PI = 2.0 * np.pi

#: Codes of the formulas compiled in :mod:`vfnav.curves._kernels` (:attr:`CurveSpec.code`);
#: ``FORMULA_TAPE`` is a user's formula curve, its parameters a packed tape
#: (:func:`vfnav.curves._kernels.pack_tape`).
(FORMULA_CIRCLE, FORMULA_ELLIPSE, FORMULA_KNOT, FORMULA_RIPPLE, FORMULA_EIGHT,
 FORMULA_ESPCOPTER, FORMULA_TREFOIL, FORMULA_LEMNISCATE, FORMULA_TAPE) = range(9)
#: The time-varying saddle (5.6): its compiled formula reads ``t`` from its packed parameters
#: (:func:`vfnav.curves._kernels.pack_named_tv`); after the user kernels' codes 9 and 10.
FORMULA_SADDLE = 11


# ---------------------------------------------------------------------------- the spec
@dataclass(frozen=True, eq=False)
class CurveSpec:
    """A named curve of the thesis: its formula, derivatives, parameters and interval.

    The six callables share one signature, ``f(s, t=0.0, params=None)``: ``s`` of
    shape ``(m,)`` (any shape ``(...)`` broadcasts, following the batching rule of
    the conventions), ``t`` the time in seconds (ignored by static curves), and
    ``params`` an optional mapping that overrides some of :attr:`defaults`. Each
    returns an array of shape ``(m, dim)`` (``s.shape + (dim,)``). The arguments are
    checked at every call (see :meth:`resolve`); the checks cost microseconds.

    Specs compare by identity (``eq=False``): there is one object per curve.

    Attributes
    ----------
    name : str
        Key in :data:`CURVES`.
    description : str
        One line, with the thesis equation (or section) it implements.
    dim : int
        Dimension ``n`` of the space (2 or 3).
    closed : bool
        True when ``r(s0) = r(s1)`` with all derivatives (the curve is periodic).
    interval : tuple of float
        Parameter interval ``(s0, s1)``.
    time_varying : bool
        True when ``r`` depends on ``t`` (only ``saddle``).
    defaults : Mapping[str, float]
        Read-only map of parameter name to its default, the thesis' value.
    r, dr, d2r, d3r : callable
        ``r(s, t)`` and its first three derivatives in ``s``.
    dr_dt : callable
        Partial derivative of ``r`` in ``t`` at fixed ``s`` (zeros for static curves).
    d2r_dsdt : callable
        Mixed derivative ``d2r/(ds dt)`` (zeros for static curves).
    positive : frozenset of str
        Parameters that must be ``> 0`` (radii, semi-axes, scales).
    integer : frozenset of str
        Parameters that must be integers (a frequency that keeps the curve closed).
    kernels : Mapping[str, callable]
        The unchecked formulas ``f(s, t, values)``, ``values`` from :meth:`values`.
    basis, columns : callable or None
        The formula in two parts, written once for numpy arrays and scalars (see below).
    code : int or None
        Code of the compiled formula (None: numpy only).
    """

    name: str
    description: str
    dim: int
    closed: bool
    interval: tuple[float, float]
    time_varying: bool
    defaults: Mapping[str, float]
    r: Callable[..., np.ndarray]
    dr: Callable[..., np.ndarray]
    d2r: Callable[..., np.ndarray]
    d3r: Callable[..., np.ndarray]
    dr_dt: Callable[..., np.ndarray]
    d2r_dsdt: Callable[..., np.ndarray]
    positive: frozenset[str] = frozenset()
    integer: frozenset[str] = frozenset()
    #: The same formulas without the boundary checks, ``f(s, t, values)`` with ``s`` a float
    #: array and ``values`` the resolved parameters as a tuple in the order of :attr:`defaults`
    #: (:meth:`values`): the hot path of :func:`vfnav.curves.named`.
    #: Besides the six above, ``"derivatives"``: ``(s, t, params, order) -> (r, dr, ...)`` up
    #: to ``order``, the same values computed in one evaluation (shared trigonometric terms).
    kernels: Mapping[str, Callable[..., np.ndarray]] = field(
        default_factory=lambda: MappingProxyType({}))
    #: The formula itself, in two parts written with numpy ufuncs so that they work on arrays
    #: and on scalars alike: ``basis(s, t, values)`` (the trigonometric terms, a tuple) and
    #: ``columns(order, basis, t, values)`` (the ``dim`` coordinates of ``d^order r/ds^order``).
    #: The numpy path calls them on arrays; :mod:`vfnav.curves._kernels` compiles the very same
    #: functions for one parameter.
    basis: Callable[..., tuple] | None = None
    columns: Callable[..., tuple] | None = None
    #: Code of the compiled formula in :mod:`vfnav.curves._kernels` (None: numpy only, the
    #: time-varying ``saddle``).
    code: int | None = None

    def __reduce__(self) -> tuple[Any, tuple[str]]:
        """Copies and pickles of a spec are the one spec of its name (:data:`CURVES`)."""
        return _spec_of, (self.name,)

    def resolve(self, params: Mapping[str, Any] | None = None) -> dict[str, float]:
        """Merge ``params`` into the defaults after checking them.

        Parameters
        ----------
        params : Mapping[str, float] or None
            Overrides of some of :attr:`defaults`; ``None`` keeps them all.

        Returns
        -------
        dict[str, float]
            Every parameter of the curve, as Python floats.

        Raises
        ------
        TypeError
            For a key that is not a parameter of this curve (the key is named).
        ValueError
            For a value that is not a finite real number, a non-positive value of a
            parameter in :attr:`positive`, or a non-integer one in :attr:`integer`.
        """
        return _resolve(self.name, self.defaults, self.positive, self.integer, params)

    def values(self, params: Mapping[str, Any] | None = None) -> tuple[float, ...]:
        """The checked parameters as a tuple in the order of :attr:`defaults`.

        This is the form the raw formulas (:attr:`kernels`, :attr:`basis`, :attr:`columns`)
        take.

        Parameters
        ----------
        params : Mapping[str, float] or None
            Overrides of some of :attr:`defaults` (checked as by :meth:`resolve`).

        Returns
        -------
        tuple of float
            Every parameter of the curve, in the order of :attr:`defaults`.
        """
        p = self.resolve(params)
        return tuple(p[k] for k in self.defaults)


def _spec_of(name: str) -> CurveSpec:
    """The spec of a named curve, for :meth:`CurveSpec.__reduce__`."""
    return CURVES[name]


def _resolve(
    name: str,
    defaults: Mapping[str, float],
    positive: frozenset[str],
    integer: frozenset[str],
    params: Mapping[str, Any] | None,
) -> dict[str, float]:
    """Check ``params`` against a curve's parameters and merge it into the defaults."""
    out = dict(defaults)
    if params is None:
        return out
    if not isinstance(params, Mapping):
        raise expected("params", "be a mapping of parameter name to float", type(params).__name__)
    for key, value in params.items():
        if key not in defaults:
            known = ", ".join(defaults) if defaults else "none"
            raise TypeError(
                f"Expected `params` of curve `{name}` to have keys among ({known}), "
                f"got unknown key `{key}`"
            )
        label = f"params['{key}']"
        v = as_positive(value, label) if key in positive else as_finite_scalar(value, label)
        if key in integer and v != round(v):
            raise expected(label, "be an integer (so the curve stays closed)", v)
        out[key] = v
    return out


def _public(
    kernel: Formula,
    label: str,
    name: str,
    defaults: Mapping[str, float],
    positive: frozenset[str],
    integer: frozenset[str],
) -> Callable[..., np.ndarray]:
    """Wrap a raw formula with the boundary checks of ``s``, ``t`` and ``params``."""

    def f(s: Any, t: float = 0.0, params: Mapping[str, Any] | None = None) -> np.ndarray:
        s_arr = as_finite_array(s, "s")
        t_val = as_finite_scalar(t, "t")
        p = _resolve(name, defaults, positive, integer, params)
        return kernel(s_arr, t_val, tuple(p[k] for k in defaults))

    f.__name__ = f.__qualname__ = f"{name}_{label}"
    f.__doc__ = (
        f"``{label}`` of curve `{name}`: ``(s, t=0.0, params=None)`` "
        f"-> array of shape ``s.shape + (dim,)``."
    )
    return f


def _zeros(dim: int) -> Formula:
    """Formula that is zero everywhere (time derivatives of a static curve)."""

    def _zero(s: np.ndarray, t: float, p: Mapping[str, float]) -> np.ndarray:
        return np.zeros(np.shape(s) + (dim,))

    return _zero


#: A curve's formulas come in two parts, so that ``r`` and its derivatives share their work:
#: ``basis(s, t, params)`` computes the trigonometric terms once (a tuple of arrays), and
#: ``columns(order, basis, t, params)`` gives the coordinates of ``d^order r / ds^order`` from
#: them (a tuple of ``dim`` arrays or floats).
Basis = Callable[[np.ndarray, float, Mapping[str, float]], tuple]
Columns = Callable[[int, tuple, float, Mapping[str, float]], tuple]


def _formula(basis: Basis, columns: Columns, order: int) -> Formula:
    """The raw formula of ``d^order r / ds^order``."""

    def _f(s, t, p):
        return _stack(*columns(order, basis(s, t, p), t, p), like=s)

    return _f


def _derivatives(basis: Basis, columns: Columns, dim: int) -> Callable[..., tuple]:
    """``(s, t, params, order) -> (r, dr/ds, ..., d^order r / ds^order)`` in one evaluation.

    The same values, to the bit, as the formulas one by one (the same expressions on the same
    terms), with the trigonometric terms computed once and one output allocation.
    """

    def _all(s, t, p, order):
        b = basis(s, t, p)
        out = np.empty((order + 1,) + np.shape(s) + (dim,))
        for k in range(order + 1):
            for i, c in enumerate(columns(k, b, t, p)):
                out[k, ..., i] = c
        return tuple(out)

    return _all


def _make(
    name: str,
    description: str,
    dim: int,
    defaults: dict[str, float],
    basis: Basis,
    columns: Columns,
    dr_dt: Formula | None = None,
    d2r_dsdt: Formula | None = None,
    positive: tuple[str, ...] = (),
    integer: tuple[str, ...] = (),
    interval: tuple[float, float] = (0.0, _TWO_PI),
    closed: bool = True,
    code: int | None = None,
) -> CurveSpec:
    """Build a :class:`CurveSpec` from its formulas (``None`` time derivatives: static)."""
    time_varying = dr_dt is not None
    dflt = MappingProxyType({k: float(v) for k, v in defaults.items()})
    pos, ints = frozenset(positive), frozenset(integer)
    if dr_dt is None:
        dr_dt = _zeros(dim)
    if d2r_dsdt is None:
        d2r_dsdt = _zeros(dim)
    r, dr, d2r, d3r = (_formula(basis, columns, k) for k in range(4))

    def wrap(k: Formula, label: str) -> Callable[..., np.ndarray]:
        return _public(k, label, name, dflt, pos, ints)

    return CurveSpec(
        name=name,
        description=description,
        dim=dim,
        closed=closed,
        interval=(float(interval[0]), float(interval[1])),
        time_varying=time_varying,
        defaults=dflt,
        r=wrap(r, "r"),
        dr=wrap(dr, "dr"),
        d2r=wrap(d2r, "d2r"),
        d3r=wrap(d3r, "d3r"),
        dr_dt=wrap(dr_dt, "dr_dt"),
        d2r_dsdt=wrap(d2r_dsdt, "d2r_dsdt"),
        positive=pos,
        integer=ints,
        kernels=MappingProxyType({"r": r, "dr": dr, "d2r": d2r, "d3r": d3r, "dr_dt": dr_dt,
                                  "d2r_dsdt": d2r_dsdt,
                                  "derivatives": _derivatives(basis, columns, dim)}),
        basis=basis,
        columns=columns,
        code=code,
    )


def _stack(*cols: np.ndarray | float, like: np.ndarray) -> np.ndarray:
    """Stack coordinate columns on a new last axis, broadcasting constants to ``like``."""
    out = np.empty(np.shape(like) + (len(cols),))
    for i, c in enumerate(cols):
        out[..., i] = c
    return out


# ----------------------------------------------------------------------- circle (2D)
# r = [cx + R cos s, cy + R sin s]; each s-derivative turns (cos, sin) by 90 degrees.
def cos_sin(s, t, p):
    """``cos s, sin s``."""
    return np.cos(s), np.sin(s)


def circle_columns(order, b, t, p):
    """Columns of ``d^order r / ds^order`` of the circle; ``p = (radius, center_x, center_y)``."""
    R = p[0]
    cs, sn = b
    if order == 0:
        return p[1] + R * cs, p[2] + R * sn
    if order == 1:
        return -R * sn, R * cs
    if order == 2:
        return -R * cs, -R * sn
    return R * sn, -R * cs


# ---------------------------------------------------------------------- ellipse (2D)
# r = [cx + a cos s, cy + b sin s]  (Figure 3.2 with a = 2.0, b = 1.2; Sections 5.3.2.1, 5.3.2.4)
def ellipse_columns(order, b, t, p):
    """Columns of the ellipse; ``p = (a, b, center_x, center_y)``."""
    a, bb = p[0], p[1]
    cs, sn = b
    if order == 0:
        return p[2] + a * cs, p[3] + bb * sn
    if order == 1:
        return -a * sn, bb * cs
    if order == 2:
        return -a * cs, -bb * sn
    return a * sn, -bb * cs


# ------------------------------------------------------------------------ knot (5.2)
# r = k [sin s + 2 sin 2s, cos s - 2 cos 2s, -sin 3s] + [0, 0, z0]
def knot_basis(s, t, p):
    """``sin s, cos s, sin 2s, cos 2s, sin 3s, cos 3s``."""
    return (np.sin(s), np.cos(s), np.sin(2 * s), np.cos(2 * s), np.sin(3 * s),
            np.cos(3 * s))


def knot_columns(order, b, t, p):
    """Columns of the knot (5.2); ``p = (scale, offset_z)``."""
    k = p[0]
    sn, cs, sn2, cs2, sn3, cs3 = b
    if order == 0:
        return k * (sn + 2 * sn2), k * (cs - 2 * cs2), p[1] - k * sn3
    if order == 1:
        return k * (cs + 4 * cs2), k * (-sn + 4 * sn2), -3 * k * cs3
    if order == 2:
        return k * (-sn - 8 * sn2), k * (-cs + 8 * cs2), 9 * k * sn3
    return k * (-cs - 16 * cs2), k * (sn - 16 * sn2), 27 * k * cs3


# --------------------------------------------------------------- ripple circle (5.3)
# r = [R cos s, R sin s, h + A cos(w s)]
def ripple_basis(s, t, p):
    """``cos s, sin s, cos ws, sin ws``."""
    ws = p[2] * s
    return np.cos(s), np.sin(s), np.cos(ws), np.sin(ws)


def ripple_columns(order, b, t, p):
    """Columns of the rippled circle (5.3); ``p = (radius, amplitude, frequency, height)``."""
    R, A, w = p[0], p[1], p[2]
    cs, sn, cw, sw = b
    if order == 0:
        return R * cs, R * sn, p[3] + A * cw
    if order == 1:
        return -R * sn, R * cs, -A * w * sw
    if order == 2:
        return -R * cs, -R * sn, -A * w**2 * cw
    return R * sn, -R * cs, A * w**3 * sw


# ------------------------------------------------------------------------ eight (5.5)
# r = [c1 cos s, c2 sin 2s, h0 + c3 sin s]
def cos_sin_2(s, t, p):
    """``cos s, sin s, cos 2s, sin 2s``."""
    return np.cos(s), np.sin(s), np.cos(2 * s), np.sin(2 * s)


def eight_columns(order, b, t, p):
    """Columns of the figure eight (5.5); ``p = (c1, c2, c3, h0)``."""
    c1, c2, c3 = p[0], p[1], p[2]
    cs, sn, cs2, sn2 = b
    if order == 0:
        return c1 * cs, c2 * sn2, p[3] + c3 * sn
    if order == 1:
        return -c1 * sn, 2 * c2 * cs2, c3 * cs
    if order == 2:
        return -c1 * cs, -4 * c2 * sn2, -c3 * sn
    return c1 * sn, -8 * c2 * cs2, -c3 * cs


# ----------------------------------------------------------------------- saddle (5.6)
# r(s, t) = R_z(w1 t) q(s, t),  q = [c1 cos s, c2 sin s, h0 + C(t) cos^2 s],  C = c3 cos(w2 t).
# With cos^2 s = (1 + cos 2s)/2:  q3' = -C sin 2s, q3'' = -2C cos 2s, q3''' = 4C sin 2s.
# dr/dt = w1 R_z'(w1 t) q + R_z q_t, with R_z' = dR_z/dtheta and q_t = [0, 0, C'(t) cos^2 s],
# C' = -c3 w2 sin(w2 t); d2r/dsdt = w1 R_z' q_s + R_z q_st, q_st = [0, 0, -C' sin 2s].
@register_jitable
def _rot_z(theta: float, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First two components of ``R_z(theta) [x, y, .]``."""
    c, sn = np.cos(theta), np.sin(theta)
    return c * x - sn * y, sn * x + c * y


@register_jitable
def _rot_z_prime(theta: float, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First two components of ``dR_z/dtheta [x, y, .]`` (its third row is zero)."""
    c, sn = np.cos(theta), np.sin(theta)
    return -sn * x - c * y, c * x - sn * y


@register_jitable
def _saddle_q_columns(order, b, t, p):
    """``d^order q / ds^order`` of the unrotated saddle from ``cos s, sin s, cos 2s, sin 2s``."""
    c1, c2 = p[0], p[1]
    C = p[2] * np.cos(p[4] * t)
    cs, sn, c2s, s2s = b
    if order == 0:
        return c1 * cs, c2 * sn, p[5] + C * cs**2
    if order == 1:
        return -c1 * sn, c2 * cs, -C * s2s
    if order == 2:
        return -c1 * cs, -c2 * sn, -2 * C * c2s
    return c1 * sn, -c2 * cs, 4 * C * s2s


def saddle_columns(order, b, t, p):
    """Columns of ``d^order r / ds^order`` of the saddle (5.6); ``p = (c1, c2, c3, w1, w2, h0)``."""
    x, y, z = _saddle_q_columns(order, b, t, p)
    xr, yr = _rot_z(p[3] * t, x, y)
    return xr, yr, z


def saddle_time_columns(order, b, t, p):
    """Columns of ``dr/dt`` (``order`` 0) or ``d2r/dsdt`` (``order`` 1) of the saddle (5.6)
    from the basis ``cos s, sin s, cos 2s, sin 2s``."""
    x, y, _ = _saddle_q_columns(order, b, t, p)
    xr, yr = _rot_z_prime(p[3] * t, x, y)
    dC = -p[2] * p[4] * np.sin(p[4] * t)
    if order == 0:
        return p[3] * xr, p[3] * yr, dC * b[0] ** 2
    return p[3] * xr, p[3] * yr, -dC * b[3]


def _saddle_dr_dt(s, t, p):
    return _stack(*saddle_time_columns(0, cos_sin_2(s, t, p), t, p), like=s)


def _saddle_d2r_dsdt(s, t, p):
    return _stack(*saddle_time_columns(1, cos_sin_2(s, t, p), t, p), like=s)


# -------------------------------------------------------------------- espcopter (5.7)
# r = [x0 - c1 cos s, y0 + c2 sin 2s, h0]
def esp_columns(order, b, t, p):
    """Columns of the ESPcopter curve (5.7); ``p = (c1, c2, x0, y0, h0)``."""
    c1, c2 = p[0], p[1]
    cs, sn, cs2, sn2 = b
    if order == 0:
        return p[2] - c1 * cs, p[3] + c2 * sn2, p[4]
    if order == 1:
        return c1 * sn, 2 * c2 * cs2, 0.0
    if order == 2:
        return c1 * cs, -4 * c2 * sn2, 0.0
    return -c1 * sn, -8 * c2 * cs2, 0.0


# ---------------------------------------------------------------------- trefoil (5.8)
# r = [cos s + cos 2s, sin s - sin 2s]
def trefoil_columns(order, b, t, p):
    """Columns of the trefoil (5.8); no parameters."""
    cs, sn, cs2, sn2 = b
    if order == 0:
        return cs + cs2, sn - sn2
    if order == 1:
        return -sn - 2 * sn2, cs - 2 * cs2
    if order == 2:
        return -cs - 4 * cs2, -sn + 4 * sn2
    return sn + 8 * sn2, -cs + 8 * cs2


# ------------------------------------------------------------------- lemniscate (5.10)
# r = [a cos s / (1 + sin^2 s), 2 sqrt(2) b cos s sin s / (1 + sin^2 s)].
# With 1 + sin^2 s = (3 - cos 2s)/2 and 2 cos s sin s = sin 2s:
#   r = h(s) [N, M],  N = 2a cos s,  M = 2 sqrt(2) b sin 2s,  h = 1/g,  g = 3 - cos 2s,
# and the derivatives follow from Leibniz's rule on N h and M h, with
#   h' = -g'/g^2,  h'' = -g''/g^2 + 2 g'^2/g^3,  h''' = -g'''/g^2 + 6 g' g''/g^3 - 6 g'^3/g^4,
#   g' = 2 sin 2s,  g'' = 4 cos 2s,  g''' = -8 sin 2s.
def lemniscate_basis(s, t, p):
    """Derivatives 0..3 of ``N``, ``M`` and ``h``, flat: ``(N0..N3, M0..M3, h0..h3)``;
    ``p = (a, b)``."""
    a, b = p[0], p[1]
    cs, sn = np.cos(s), np.sin(s)
    c2s, s2s = np.cos(2 * s), np.sin(2 * s)
    kb = 2.0 * np.sqrt(2.0) * b
    g, g1, g2, g3 = 3.0 - c2s, 2.0 * s2s, 4.0 * c2s, -8.0 * s2s
    h0 = 1.0 / g
    h1 = -g1 * h0**2
    h2 = -g2 * h0**2 + 2 * g1**2 * h0**3
    h3 = -g3 * h0**2 + 6 * g1 * g2 * h0**3 - 6 * g1**3 * h0**4
    return (2 * a * cs, -2 * a * sn, -2 * a * cs, 2 * a * sn,
            kb * s2s, 2 * kb * c2s, -4 * kb * s2s, -8 * kb * c2s,
            h0, h1, h2, h3)


def lemniscate_columns(order, b, t, p):
    """Columns of the lemniscate (5.10) by Leibniz's rule on ``N h`` and ``M h``."""
    N0, N1, N2, N3, M0, M1, M2, M3, h0, h1, h2, h3 = b
    if order == 0:
        return N0 * h0, M0 * h0
    if order == 1:
        return N1 * h0 + N0 * h1, M1 * h0 + M0 * h1
    if order == 2:
        return (N2 * h0 + 2 * N1 * h1 + N0 * h2, M2 * h0 + 2 * M1 * h1 + M0 * h2)
    return (N3 * h0 + 3 * N2 * h1 + 3 * N1 * h2 + N0 * h3,
            M3 * h0 + 3 * M2 * h1 + 3 * M1 * h2 + M0 * h3)


# --------------------------------------------------------------------------- registry
CURVES: dict[str, CurveSpec] = {
    spec.name: spec
    for spec in (
        _make(
            "circle",
            "Circle [cx + R cos s, cy + R sin s] (Sections 2.1.1 and 5.3.3; no equation number)",
            2, {"radius": 1.0, "center_x": 0.0, "center_y": 0.0},
            cos_sin, circle_columns, positive=("radius",), code=FORMULA_CIRCLE,
        ),
        _make(
            "ellipse",
            "Ellipse [cx + a cos s, cy + b sin s] (Section 3.3.1, Figure 3.2: a = 2.0, b = 1.2)",
            2, {"a": 2.0, "b": 1.2, "center_x": 0.0, "center_y": 0.0},
            cos_sin, ellipse_columns, positive=("a", "b"), code=FORMULA_ELLIPSE,
        ),
        _make(
            "knot",
            "Trefoil knot k[sin s + 2 sin 2s, cos s - 2 cos 2s, -sin 3s] + [0, 0, z0] (5.2)",
            3, {"scale": 1.0, "offset_z": 0.0},
            knot_basis, knot_columns, positive=("scale",), code=FORMULA_KNOT,
        ),
        _make(
            "ripple_circle",
            "Rippled circle [R cos s, R sin s, h + A cos(w s)], R = 2, A = 0.2, w = 6 (5.3)",
            3, {"radius": 2.0, "amplitude": 0.2, "frequency": 6.0, "height": 0.0},
            ripple_basis, ripple_columns,
            positive=("radius",), integer=("frequency",), code=FORMULA_RIPPLE,
        ),
        _make(
            "eight",
            "Figure eight [c1 cos s, c2 sin 2s, h0 + c3 sin s], c1=6, c2=3, c3=1, h0=5 (5.5)",
            3, {"c1": 6.0, "c2": 3.0, "c3": 1.0, "h0": 5.0},
            cos_sin_2, eight_columns, code=FORMULA_EIGHT,
        ),
        _make(
            "saddle",
            "Rotating saddle R_z(w1 t)[c1 cos s, c2 sin s, h0 + c3 cos(w2 t) cos^2 s] (5.6)",
            3, {"c1": 5.0, "c2": 5.0, "c3": 3.5, "w1": 0.05, "w2": 0.025, "h0": 7.0},
            cos_sin_2, saddle_columns,
            dr_dt=_saddle_dr_dt, d2r_dsdt=_saddle_d2r_dsdt, code=FORMULA_SADDLE,
        ),
        _make(
            "espcopter",
            "ESPcopter curve [x0 - c1 cos s, y0 + c2 sin 2s, h0] (5.7; planar eight at h0)",
            3, {"c1": 1.2, "c2": 0.75, "x0": -0.3, "y0": 0.1, "h0": 0.6},
            cos_sin_2, esp_columns, code=FORMULA_ESPCOPTER,
        ),
        _make(
            "trefoil",
            "Trefoil [cos s + cos 2s, sin s - sin 2s], triple point at 0 (5.8)",
            2, {},
            cos_sin_2, trefoil_columns, code=FORMULA_TREFOIL,
        ),
        _make(
            "lemniscate",
            "Lemniscate [a cos s, 2 sqrt(2) b cos s sin s] / (1 + sin^2 s), a = 4, b = 1.5 (5.10)",
            2, {"a": 4.0, "b": 1.5},
            lemniscate_basis, lemniscate_columns, positive=("a", "b"),
            code=FORMULA_LEMNISCATE,
        ),
    )
}
"""Registry of the thesis' named curves, by name. Parameters and equations:

- ``circle`` (Sections 2.1.1, 5.3.3): ``[cx + R cos s, cy + R sin s]``; radius=1, center_x=0,
  center_y=0.
- ``ellipse`` (Section 3.3.1, Fig. 3.2; Sections 5.3.2.1 and 5.3.2.4 use a, b = 1.7, 1.0 and
  8, 12): ``[cx + a cos s, cy + b sin s]``; a=2.0, b=1.2, center_x=0, center_y=0.
- ``knot`` (5.2): ``scale [sin s + 2 sin 2s, cos s - 2 cos 2s, -sin 3s] + [0, 0, offset_z]``.
- ``ripple_circle`` (5.3): ``[R cos s, R sin s, height + A cos(w s)]``; radius=2,
  amplitude=0.2, frequency=6 (an integer, so the curve closes), height=0.
- ``eight`` (5.5): ``[c1 cos s, c2 sin 2s, h0 + c3 sin s]``; c1=6, c2=3, c3=1, h0=5.
- ``saddle`` (5.6), time-varying: ``R_z(w1 t) [c1 cos s, c2 sin s, h0 + c3 cos(w2 t) cos^2 s]``;
  c1=c2=5, c3=3.5, w1=0.05 rad/s, w2=0.025 rad/s, h0=7.
- ``espcopter`` (5.7): ``[x0 - c1 cos s, y0 + c2 sin 2s, h0]``; c1=1.2, c2=0.75, x0=-0.3,
  y0=0.1, h0=0.6. The thesis calls it an ellipse, but ``sin 2s`` makes it a planar figure
  eight that crosses itself at ``[x0, y0, h0]`` (s = pi/2 and 3 pi/2), as printed.
- ``trefoil`` (5.8): ``[cos s + cos 2s, sin s - sin 2s]``, no parameters; passes through the
  origin three times (s = pi/3, pi, 5 pi/3).
- ``lemniscate`` (5.10): ``[a cos s / (1 + sin^2 s), 2 sqrt(2) b cos s sin s / (1 + sin^2 s)]``;
  a=4, b=1.5 (half extents in x and y); crosses itself at the origin (s = pi/2, 3 pi/2).

All are closed on ``s`` in ``[0, 2 pi]``.
"""


def names() -> list[str]:
    """Names of the curves in :data:`CURVES`, sorted.

    Returns
    -------
    list of str
        Sorted keys of :data:`CURVES`.
    """
    return sorted(CURVES)


# ---------------------------------------------------------------------------- letters
#: The letters of Section 5.3.1.1 (Figure 5.18).
LETTERS = ("U", "F", "M", "G")

#: Stroke width of the block letters, as a fraction of the height.
_STROKE = 0.2

#: Fillet radius at every corner, as a fraction of the height. It sets the reach of the
#: outline (delta_0 = fillet radius, the distance from a filleted corner to its centre),
#: and it keeps the chords of the equally spaced samples within 1e-3 of each other at
#: 1000 points: a chord of arc length ds on radius rho is shorter by (ds/rho)^2/24.
_FILLET = 0.05

#: Fewest points :func:`letter` accepts: the spacing (perimeter <= 6.5 heights) then stays
#: below the fillet radius (the reach), so the sampled polygon cannot cross itself.
MIN_LETTER_POINTS = 200

# Polygons of the block letters at height 1, counter-clockwise, lower-left corner at the
# origin, stroke _STROKE = 0.2.
_POLYGONS: dict[str, tuple[tuple[float, float], ...]] = {
    "U": ((0.0, 0.0), (0.8, 0.0), (0.8, 1.0), (0.6, 1.0), (0.6, 0.2), (0.2, 0.2), (0.2, 1.0),
          (0.0, 1.0)),
    "F": ((0.0, 0.0), (0.2, 0.0), (0.2, 0.4), (0.55, 0.4), (0.55, 0.6), (0.2, 0.6), (0.2, 0.8),
          (0.7, 0.8), (0.7, 1.0), (0.0, 1.0)),
    "M": ((0.0, 0.0), (0.2, 0.0), (0.2, 0.65), (0.5, 0.3), (0.8, 0.65), (0.8, 0.0), (1.0, 0.0),
          (1.0, 1.0), (0.8, 1.0), (0.5, 0.62), (0.2, 1.0), (0.0, 1.0)),
    "G": ((0.0, 0.0), (0.8, 0.0), (0.8, 0.58), (0.4, 0.58), (0.4, 0.38), (0.6, 0.38),
          (0.6, 0.2), (0.2, 0.2), (0.2, 0.8), (0.8, 0.8), (0.8, 1.0), (0.0, 1.0)),
}


def _filleted_pieces(poly: np.ndarray, rho: float) -> list[tuple]:
    """Round every corner of a closed polygon with an arc of radius ``rho``.

    Returns the outline as pieces, in order: ``("arc", centre, radius, angle0, sweep)``
    at each vertex (sweep signed: > 0 for a left turn) followed by ``("line", p0, p1)``
    to the next vertex's arc.
    """
    k = len(poly)
    d_out = np.roll(poly, -1, axis=0) - poly
    d_out /= np.linalg.norm(d_out, axis=1, keepdims=True)
    d_in = np.roll(d_out, 1, axis=0)
    cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    dot = np.sum(d_in * d_out, axis=1)
    phi = np.arctan2(cross, dot)  # signed turning angle at each vertex
    tdist = rho * np.tan(np.abs(phi) / 2)
    start = poly - tdist[:, None] * d_in  # arc starts (tangent point on the incoming edge)
    end = poly + tdist[:, None] * d_out  # arc ends (tangent point on the outgoing edge)
    edge = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1)
    if np.any(edge - tdist - np.roll(tdist, -1) <= 0):  # pragma: no cover - design guard
        raise RuntimeError("fillet radius too large for the letter polygon")
    pieces: list[tuple] = []
    for i in range(k):
        left = np.array([-d_in[i, 1], d_in[i, 0]])
        centre = start[i] + np.sign(phi[i]) * rho * left
        rel = start[i] - centre
        pieces.append(("arc", centre, rho, float(np.arctan2(rel[1], rel[0])), float(phi[i])))
        pieces.append(("line", end[i], start[(i + 1) % k]))
    return pieces


def _sample_pieces(pieces: list[tuple], n: int) -> np.ndarray:
    """``n`` points equally spaced in arc length along the pieces, from the first piece's start."""
    lengths = np.array(
        [abs(pc[2] * pc[4]) if pc[0] == "arc" else float(np.linalg.norm(pc[2] - pc[1]))
         for pc in pieces]
    )
    cum = np.concatenate(([0.0], np.cumsum(lengths)))
    sigma = np.arange(n) * (cum[-1] / n)
    which = np.clip(np.searchsorted(cum, sigma, side="right") - 1, 0, len(pieces) - 1)
    out = np.empty((n, 2))
    for j, pc in enumerate(pieces):
        m = which == j
        if not np.any(m):
            continue
        u = (sigma[m] - cum[j]) / lengths[j]  # fraction of the piece, in [0, 1)
        if pc[0] == "arc":
            _, c, rad, a0, sweep = pc
            ang = a0 + u * sweep
            out[m] = c + rad * np.column_stack((np.cos(ang), np.sin(ang)))
        else:
            _, p0, p1 = pc
            out[m] = p0 + u[:, None] * (p1 - p0)
    return out


def letter(ch: str, n_points: int = 1000, height: float = 1.0) -> np.ndarray:
    """Outline of a block letter as a closed curve of equally spaced points (Section 5.3.1.1).

    The thesis followed the letters U, F, M and G, each "a sequence of 1000 points"
    (Figure 5.18). Each outline here is a block letter of stroke ``0.2 height`` whose
    corners are rounded with arcs of radius ``0.05 height`` (so the curve has a positive
    reach, ``delta_0 = 0.05 height``, like a font outline), sampled at ``n_points``
    points equally spaced in arc length. The curve is simple (no self-intersections) and
    runs counter-clockwise; its bounding box has its lower-left corner at the origin and
    height ``height``. The closing segment, from the last point to the first, is implicit:
    no point is repeated.

    Parameters
    ----------
    ch : str
        One of :data:`LETTERS`: ``"U"``, ``"F"``, ``"M"`` or ``"G"`` (G is a block G, a C
        with a bar).
    n_points : int
        Number of points, at least :data:`MIN_LETTER_POINTS` (so the spacing stays below
        the reach and the polygon through the points is simple too).
    height : float
        Height of the letter, in metres; ``> 0``.

    Returns
    -------
    numpy.ndarray, shape (n_points, 2)
        Points of the closed curve, counter-clockwise, starting at the lower-left corner.
        Consecutive chords differ from the arc-length spacing by at most
        ``(ds / 0.05 height)^2 / 24`` relative (on the fillets), under 1e-3 at 1000 points.

    Raises
    ------
    ValueError
        For an unknown letter, too few points or a non-positive height.
    """
    if not isinstance(ch, str) or ch not in _POLYGONS:
        raise expected("ch", f"be one of {', '.join(LETTERS)}", repr(ch))
    n_points = as_count(n_points, "n_points", MIN_LETTER_POINTS)
    h = as_positive(height, "height")
    poly = np.array(_POLYGONS[ch], dtype=np.float64)
    pts = _sample_pieces(_filleted_pieces(poly, _FILLET), int(n_points))
    return pts * h
