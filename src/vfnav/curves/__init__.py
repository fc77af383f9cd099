"""Curves in n dimensions and their exact closest points (thesis Section 3.1, Section 5.1).

Kinds: :class:`Parametric` (a user's ``r(s)`` or ``r(s, t)``), :class:`Polyline` (a sequence
of points), :class:`Spline` (smooth through waypoints), and the thesis' named curves from
:func:`named`. Every kind follows the :class:`Curve` protocol: one required method,
``derivatives(s, t, order)``, and defaults for everything else.
"""

from __future__ import annotations

from typing import Any

from ._base import ClosestPoint, Curve
from ._parametric import Parametric
from ._polyline import Polyline
from ._spline import Spline

__all__ = ["Curve", "ClosestPoint", "Parametric", "Polyline", "Spline", "named", "names"]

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


def named(name: str, **params: Any) -> Curve:
    """One of the thesis' named curves, with its parameters (defaults are the thesis' values).

    Parameters
    ----------
    name : str
        A name from :func:`names`, e.g. ``"knot"`` (5.2), ``"saddle"`` (5.6), ``"letter_G"``.
    **params : float
        Curve parameters overriding the defaults (see ``vfnav.curves.describe(name)``). The
        letters take ``n_points`` (default 1000) and ``height`` (default 1).

    Returns
    -------
    Curve
        A :class:`Parametric` curve with analytic derivatives, or a :class:`Polyline` for the
        letters.
    """
    from ._library import CURVES, LETTERS, letter

    if not isinstance(name, str):
        raise TypeError(f"Expected `name` to be a curve name, got {type(name).__name__}")
    if name.startswith(_LETTER_PREFIX) and name[len(_LETTER_PREFIX):] in LETTERS:
        unknown = set(params) - {"n_points", "height"}
        if unknown:
            raise TypeError(f"Unknown parameter(s) {sorted(unknown)} for curve {name!r}; "
                            "expected n_points, height")
        pts = letter(name[len(_LETTER_PREFIX):], **params)
        return Polyline.from_points(pts, closed=True)
    if name not in CURVES:
        raise TypeError(f"Unknown curve {name!r}; expected one of {names()}")
    spec = CURVES[name]
    p = spec.resolve(params)
    k = spec.kernels
    if spec.time_varying:
        return Parametric(
            lambda s, t: k["r"](s, t, p), spec.interval, spec.closed,
            dr=lambda s, t: k["dr"](s, t, p), d2r=lambda s, t: k["d2r"](s, t, p),
            d3r=lambda s, t: k["d3r"](s, t, p), dr_dt=lambda s, t: k["dr_dt"](s, t, p),
            time_varying=True)
    return Parametric(
        lambda s: k["r"](s, 0.0, p), spec.interval, spec.closed,
        dr=lambda s: k["dr"](s, 0.0, p), d2r=lambda s: k["d2r"](s, 0.0, p),
        d3r=lambda s: k["d3r"](s, 0.0, p), time_varying=False)
