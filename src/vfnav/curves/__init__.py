"""Curves in n dimensions and their exact closest points (thesis Section 3.1, Section 5.1).

Kinds: :class:`Parametric` (a user's ``r(s)`` or ``r(s, t)``), :class:`Expression` (one
formula per coordinate, parsed by a grammar, never executed), :class:`Polyline` (a sequence
of points), :class:`Spline` (smooth through waypoints), :class:`Torus` (a curve of angles on the
torus, Appendix B), and the thesis' named curves from :func:`named`. Every kind follows the
:class:`Curve` protocol: one required method, ``derivatives(s, t, order)``, and defaults for
everything else.
"""

from __future__ import annotations

from typing import Any

from ._base import ClosestPoint, Curve
from ._expression import Expression, FormulaError
from ._named import NamedCurve
from ._parametric import CurveEvaluationError, NotCompiledWarning, Parametric
from ._polyline import Polyline, PolylineGeometry
from ._spline import Spline
from ._torus import Torus

__all__ = ["Curve", "ClosestPoint", "CurveEvaluationError", "Expression", "FormulaError",
           "NamedCurve", "NotCompiledWarning", "Parametric",
           "Polyline", "PolylineGeometry",
           "Spline", "Torus", "describe", "named", "names"]

_LETTER_PREFIX = "letter_"


def names() -> list[str]:
    """Names accepted by :func:`named`, sorted.

    Returns
    -------
    list of str
        The thesis' named curves and the letters ``letter_U``, ``letter_F``, ...
    """
    from ._library import CURVES, LETTERS

    return sorted(list(CURVES) + [_LETTER_PREFIX + ch for ch in LETTERS])


def describe(name: str) -> str:
    """One-line description of a named curve, with its parameters and their defaults.

    Parameters
    ----------
    name : str
        A name from :func:`names`.

    Returns
    -------
    str
        The curve's equation (with its thesis number) and ``parameter=default`` pairs.
    """
    from ._library import CURVES, LETTERS

    _check_name(name)
    if name.startswith(_LETTER_PREFIX) and name[len(_LETTER_PREFIX):] in LETTERS:
        return (f"Block letter {name[len(_LETTER_PREFIX):]} outline, a closed polyline "
                "(Section 5.3.1.1); n_points=1000, height=1.0")
    spec = CURVES[name]
    params = ", ".join(f"{k}={v:g}" for k, v in spec.defaults.items()) or "no parameters"
    return f"{spec.description}; {params}"


def _check_name(name: Any) -> None:
    from ._library import CURVES, LETTERS

    if not isinstance(name, str):
        raise TypeError(f"Expected `name` to be a curve name, got {type(name).__name__}")
    letter_ok = name.startswith(_LETTER_PREFIX) and name[len(_LETTER_PREFIX):] in LETTERS
    if not letter_ok and name not in CURVES:
        raise TypeError(f"Expected `name` to be one of {names()}, got unknown curve {name!r}")


def named(name: str, **params: Any) -> Curve:
    """One of the thesis' named curves, with its parameters (defaults are the thesis' values).

    Parameters
    ----------
    name : str
        A name from :func:`names`, e.g. ``"knot"`` (5.2), ``"saddle"`` (5.6), ``"letter_G"``.
    **params : float
        Curve parameters overriding the defaults (see :func:`describe`). The letters take
        ``n_points`` (default 1000) and ``height`` (default 1).

    Returns
    -------
    Curve
        A :class:`NamedCurve` (a :class:`Parametric` curve with analytic derivatives that
        carries its spec and parameters), or a :class:`Polyline` for the letters.

    Raises
    ------
    TypeError
        For an unknown curve or parameter name (named in the message).
    ValueError
        For a parameter value that is not finite, or not positive where it must be.
    """
    from ._library import CURVES, LETTERS, letter

    _check_name(name)
    if name.startswith(_LETTER_PREFIX) and name[len(_LETTER_PREFIX):] in LETTERS:
        unknown = sorted(set(params) - {"n_points", "height"})
        if unknown:
            raise TypeError(f"Expected parameters of curve `{name}` among (n_points, height), "
                            f"got unknown key `{unknown[0]}`")
        pts = letter(name[len(_LETTER_PREFIX):], **params)
        return Polyline.from_points(pts, closed=True)
    return NamedCurve(CURVES[name], params)
