"""G-type gain functions (Definition 10) and their companion H = sqrt(1 - G^2).

A G-type function maps the distance ``D >= 0`` to ``[0, 1]``: it is zero only at ``D = 0``,
strictly increasing while below 1, and continuous. The field weighs its convergent component
by ``G(D)`` and its traversal component by ``H(D) = sqrt(1 - G(D)^2)`` (Definition 11), so the
two always make a unit vector.

Every gain also gives its derivative (for the field's Jacobian) and its inverse (for the
ultimate bound (3.38)).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import as_positive, expected

__all__ = ["Gain", "atan", "rational", "reach_quadratic", "custom", "singular_aware",
           "SingularAwareGain", "GAIN_ATAN", "GAIN_RATIONAL", "GAIN_REACH"]

#: Codes of the built-in gains in :attr:`Gain.kernel`, for the compiled field kernels.
GAIN_ATAN, GAIN_RATIONAL, GAIN_REACH = 0, 1, 2

#: Points where a user's G is checked to be G-type (in units of the distance scale).
_CHECK_DISTANCES = np.concatenate([[0.0], np.geomspace(1e-6, 1e6, 241)])
#: A user's G may exceed 1 by rounding only.
_G_MAX_SLACK = 1e-12
#: Relative step of the central difference standing in for a user's missing dG.
_FD_REL = 1e-6
#: Bisection steps of a user's missing inverse: the bracket between two checked samples
#: (a ratio of 1.12) shrinks by 2**-60, below the resolution of a double.
_INVERSE_BISECTIONS = 60
#: Distances above which (3.45) is 1 to rounding; expm1 is clipped there to avoid overflow.
_SINGULAR_D_CLIP = 700.0


@dataclass(frozen=True)
class Gain:
    """A G-type function with its derivative and inverse.

    Parameters
    ----------
    name : str
        Short description, e.g. ``"atan(k_f=2)"``.
    G : callable
        ``G(D)`` for ``D`` of any shape, values in ``[0, 1]``.
    dG : callable
        ``dG/dD``.
    inverse : callable
        ``G^{-1}(y)`` for ``y`` in ``[0, sup G)``; ``inf`` where ``y`` is not reached.
    params : dict
        The gain's parameters, for reports.
    kernel : tuple of (int, float), optional
        ``(code, parameter)`` of a built-in gain whose formula the compiled field kernels
        evaluate (:data:`GAIN_ATAN`, :data:`GAIN_RATIONAL`, :data:`GAIN_REACH`); None for a
        user's gain, which the fields evaluate through numpy only.
    """

    name: str
    G: Callable[[np.ndarray], np.ndarray]
    dG: Callable[[np.ndarray], np.ndarray]
    inverse: Callable[[np.ndarray], np.ndarray]
    params: dict[str, float] = field(default_factory=dict)
    kernel: tuple[int, float] | None = None

    def __call__(self, D: Any) -> np.ndarray:
        """Evaluate ``G(D)``.

        Parameters
        ----------
        D : array_like
            Distances, >= 0.

        Returns
        -------
        numpy.ndarray
            ``G(D)``, same shape.
        """
        return self.G(np.asarray(D, dtype=np.float64))

    def H(self, D: Any) -> np.ndarray:
        """Evaluate ``H(D) = sqrt(1 - G(D)^2)`` (Definition 11).

        Parameters
        ----------
        D : array_like
            Distances, >= 0.

        Returns
        -------
        numpy.ndarray
            ``H(D)``, same shape.
        """
        g = self(D)
        return np.sqrt(np.maximum(1.0 - g * g, 0.0))

    def dH(self, D: Any) -> np.ndarray:
        """Evaluate ``dH/dD = -G G' / H`` (zero where ``H = 0``).

        Parameters
        ----------
        D : array_like
            Distances, >= 0.

        Returns
        -------
        numpy.ndarray
            ``dH/dD``, same shape.
        """
        D = np.asarray(D, dtype=np.float64)
        g, h = self(D), self.H(D)
        return np.where(h > 0, -g * self.dG(D) / np.where(h > 0, h, 1.0), 0.0)


# The built-in formulas, written once for numpy arrays and scalars alike: the gains below call
# them on arrays, and ``vfnav.field._kernels`` compiles the same functions for one distance.


def atan_G(D: Any, k: float) -> Any:
    """``(2/pi) atan(k D)``."""
    return (2.0 / np.pi) * np.arctan(k * D)


def atan_dG(D: Any, k: float) -> Any:
    """Derivative of :func:`atan_G`."""
    return (2.0 / np.pi) * k / (1.0 + (k * D) ** 2)


def rational_G(D: Any, k: float) -> Any:
    """``D / sqrt(D^2 + k)``."""
    return D / np.sqrt(D * D + k)


def rational_dG(D: Any, k: float) -> Any:
    """Derivative of :func:`rational_G`."""
    return k / (D * D + k) ** 1.5


def reach_G(D: Any, d0: float) -> Any:
    """``2 x - x^2`` with ``x = min(D / d0, 1)`` (3.47)."""
    x = np.minimum(D / d0, 1.0)
    return 2.0 * x - x * x


def reach_dG(D: Any, d0: float) -> Any:
    """Derivative of :func:`reach_G`: ``2/d0 - 2 D/d0^2`` below ``d0``, 0 above."""
    return (D < d0) * (2.0 / d0 - 2.0 * D / d0**2)


def atan(k_f: float = 1.0) -> Gain:
    """``G(D) = (2/pi) atan(k_f D)``, the gain of most of the thesis' experiments.

    Parameters
    ----------
    k_f : float
        Convergence gain, 1/m.

    Returns
    -------
    Gain
        The gain; its inverse gives the bound (5.4): ``tan(pi y / 2) / k_f``.
    """
    k = as_positive(k_f, "k_f")
    return Gain(
        name=f"atan(k_f={k:g})",
        G=lambda D: atan_G(D, k),
        dG=lambda D: atan_dG(D, k),
        inverse=lambda y: np.where(np.asarray(y) < 1.0,
                                   np.tan(0.5 * np.pi * np.minimum(y, 1.0)) / k, np.inf),
        params={"k_f": k},
        kernel=(GAIN_ATAN, k),
    )


def rational(k_f: float = 1.0) -> Gain:
    """``G(D) = D / sqrt(D^2 + k_f)``.

    Parameters
    ----------
    k_f : float
        Shape parameter, m^2 (larger is gentler).

    Returns
    -------
    Gain
        The gain; inverse ``sqrt(k_f y^2 / (1 - y^2))``.
    """
    k = as_positive(k_f, "k_f")
    return Gain(
        name=f"rational(k_f={k:g})",
        G=lambda D: rational_G(D, k),
        dG=lambda D: rational_dG(D, k),
        inverse=lambda y: np.where(np.asarray(y) < 1.0,
                                   np.sqrt(k * np.square(y) / np.maximum(1.0 - np.square(y),
                                                                        1e-300)), np.inf),
        params={"k_f": k},
        kernel=(GAIN_RATIONAL, k),
    )


def reach_quadratic(delta_0: float) -> Gain:
    """The quadratic of (3.47): ``G = 2D/delta_0 - D^2/delta_0^2`` below ``delta_0``, 1 above.

    With ``delta_0`` the reach of the curve (3.46), ``G = 1`` wherever a point may have several
    closest points, so those points are never approached (Section 3.3.1). Pass
    ``curve.reach()``.

    Parameters
    ----------
    delta_0 : float
        Reach of the curve, m.

    Returns
    -------
    Gain
        The gain; inverse ``delta_0 (1 - sqrt(1 - y))`` for ``y < 1``.
    """
    d0 = as_positive(delta_0, "delta_0")
    return Gain(
        name=f"reach_quadratic(delta_0={d0:g})",
        G=lambda D: reach_G(D, d0),
        dG=lambda D: reach_dG(D, d0),
        inverse=lambda y: np.where(np.asarray(y) < 1.0,
                                   d0 * (1.0 - np.sqrt(np.maximum(1.0 - np.asarray(y), 0.0))),
                                   np.inf),
        params={"delta_0": d0},
        kernel=(GAIN_REACH, d0),
    )


def custom(
    G: Callable[[np.ndarray], np.ndarray],
    dG: Callable[[np.ndarray], np.ndarray] | None = None,
    inverse: Callable[[np.ndarray], np.ndarray] | None = None,
    name: str = "custom",
    scale: float = 1.0,
) -> Gain:
    """A user's G-type function, checked on a wide range of distances.

    The checks (Definition 10): ``G`` is vectorized with finite values, ``G(0) = 0``, values
    in ``[0, 1]``, strictly increasing while below 1. A function that fails one raises a
    ``ValueError`` that says which.

    Parameters
    ----------
    G : callable
        Vectorized ``G(D)``.
    dG : callable, optional
        Its derivative; a central finite difference is used when missing.
    inverse : callable, optional
        Its inverse; when missing, a bisection on ``G`` bracketed by the checked samples.
    name : str
        Description for reports.
    scale : float
        Distance scale of the check, m: ``G`` is checked on ``scale * [0, 1e-6 .. 1e6]``.

    Returns
    -------
    Gain
        The gain.
    """
    if not callable(G):
        raise expected("G", "be callable", type(G).__name__)
    for label, fn in (("dG", dG), ("inverse", inverse)):
        if fn is not None and not callable(fn):
            raise expected(label, "be callable or None", type(fn).__name__)
    sc = as_positive(scale, "scale")
    d = _CHECK_DISTANCES * sc
    try:
        g = np.asarray(G(d), dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise expected("G", "be a vectorized function of a numpy array of distances",
                       f"{type(exc).__name__}: {exc}") from exc
    if g.shape != d.shape or not np.all(np.isfinite(g)):
        raise expected("G", "be a vectorized function with finite values", f"shape {g.shape}")
    if g[0] != 0.0:
        raise expected("G", "be zero at D = 0 (G-type, Definition 10)", f"G(0) = {g[0]:.3g}")
    if np.any(g < 0.0) or np.any(g > 1.0 + _G_MAX_SLACK):
        raise expected("G", "take values in [0, 1] (G-type)",
                       f"range [{g.min():.3g}, {g.max():.3g}]")
    below = g[:-1] < 1.0
    if np.any(np.diff(g)[below] <= 0.0):
        i = int(np.nonzero(below & (np.diff(g) <= 0.0))[0][0])
        raise expected("G", "be strictly increasing while below 1 (G-type)",
                       f"G({d[i]:.3g}) = {g[i]:.6g} >= G({d[i + 1]:.3g}) = {g[i + 1]:.6g}")

    def fd(D: np.ndarray) -> np.ndarray:
        D = np.asarray(D, dtype=np.float64)
        h = _FD_REL * np.maximum(np.abs(D), sc)
        lo = np.maximum(D - h, 0.0)
        return (np.asarray(G(D + h)) - np.asarray(G(lo))) / (D + h - lo)

    g_top = float(g.max())

    def inv(y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, dtype=np.float64)
        flat = np.clip(y.reshape(-1), 0.0, None)
        ok = flat < g_top
        i = np.clip(np.searchsorted(g, flat, side="right") - 1, 0, len(d) - 2)
        a, b = d[i], d[i + 1]
        for _ in range(_INVERSE_BISECTIONS):
            mid = 0.5 * (a + b)
            up = np.asarray(G(mid), dtype=np.float64) >= flat
            a, b = np.where(up, a, mid), np.where(up, mid, b)
        return np.where(ok, 0.5 * (a + b), np.inf).reshape(y.shape)

    return Gain(name=name, G=G, dG=dG or fd, inverse=inverse or inv)


@dataclass(frozen=True)
class SingularAwareGain:
    """``G-bar(D, E)`` of (3.45): equal to 1 on the set of points with several closest points.

    ``E`` is the distance to that set (the complement of U). The field computes ``E`` from a
    sampled singular set (see :meth:`vfnav.VectorField.singular_set`).

    Evaluated as ``a / (a + b)`` with ``a = e^D - 1`` and ``b = 1 - e^-E``, the same
    function as (3.45) without its overflow for large ``D`` or ``E``.

    Parameters
    ----------
    name : str
        Short description, for reports.
    """

    name: str = "singular_aware"

    @staticmethod
    def _ab(D: Any, E: Any) -> tuple[np.ndarray, np.ndarray]:
        D = np.minimum(np.asarray(D, dtype=np.float64), _SINGULAR_D_CLIP)
        E = np.asarray(E, dtype=np.float64)
        return np.expm1(D), -np.expm1(-E)

    def __call__(self, D: Any, E: Any) -> np.ndarray:
        """Evaluate (3.45): ``(e^D - 1) e^E / (e^D e^E - 1)``.

        Parameters
        ----------
        D : array_like
            Distance to the curve, m.
        E : array_like
            Distance to the singular set, m.

        Returns
        -------
        numpy.ndarray
            ``G-bar``, in ``[0, 1]``; 1 where ``E = 0 < D`` and 0 where ``D = 0``.
        """
        a, b = self._ab(D, E)
        den = a + b
        return np.where(den > 0, a / np.where(den > 0, den, 1.0), 0.0)

    def partials(self, D: Any, E: Any) -> tuple[np.ndarray, np.ndarray]:
        """Partial derivatives of (3.45) in ``D`` and in ``E``.

        Parameters
        ----------
        D : array_like
            Distance to the curve, m.
        E : array_like
            Distance to the singular set, m.

        Returns
        -------
        dG_dD : numpy.ndarray
            ``e^D b / (a + b)^2``, 1/m.
        dG_dE : numpy.ndarray
            ``-a e^-E / (a + b)^2``, 1/m.
        """
        a, b = self._ab(D, E)
        den = a + b
        ok = den > 0
        inv2 = np.where(ok, (1.0 / np.where(ok, den, 1.0)) ** 2, 0.0)
        return (1.0 + a) * b * inv2, -a * (1.0 - b) * inv2


def singular_aware() -> SingularAwareGain:
    """The gain (3.45) that depends on the distance ``E`` to the singular set.

    Returns
    -------
    SingularAwareGain
        The gain.
    """
    return SingularAwareGain()
