"""The thesis' named curves as a curve kind: a formula of :data:`vfnav.curves._library.CURVES`
with its parameter values."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from .._validation import expected
from ._library import CurveSpec
from ._parametric import Parametric

__all__ = ["NamedCurve"]


class NamedCurve(Parametric):
    """A named curve of the thesis (:func:`vfnav.curves.named`): its spec and parameters.

    A :class:`Parametric` curve whose ``r`` and derivatives are the spec's analytic formulas
    (:attr:`CurveSpec.kernels`), all orders in one evaluation. The parameters are checked
    once, here; the formulas then run unchecked (the curve's queries check their points and
    times at their own boundary).

    Parameters
    ----------
    spec : CurveSpec
        The curve's formula, interval and parameter names (a value of ``CURVES``).
    params : Mapping[str, float], optional
        Overrides of the spec's defaults (the thesis' values).

    Raises
    ------
    TypeError
        For a parameter name the curve does not have (named in the message).
    ValueError
        For a parameter value that is not finite, or not positive where it must be.
    """

    def __init__(self, spec: CurveSpec, params: Mapping[str, float] | None = None) -> None:
        if not isinstance(spec, CurveSpec):
            raise TypeError(f"Expected `spec` to be a CurveSpec, got {type(spec).__name__}")
        values = spec.values(params)  # TypeError naming an unknown key, ValueError for a bad one
        self._spec = spec
        self._values = values
        k = spec.kernels
        r, dr, d2r, d3r = k["r"], k["dr"], k["d2r"], k["d3r"]
        self._every = k["derivatives"]
        if spec.time_varying:
            dr_dt = k["dr_dt"]
            super().__init__(
                lambda s, t: r(s, t, values), spec.interval, spec.closed,
                dr=lambda s, t: dr(s, t, values), d2r=lambda s, t: d2r(s, t, values),
                d3r=lambda s, t: d3r(s, t, values), dr_dt=lambda s, t: dr_dt(s, t, values),
                time_varying=True)
        else:
            super().__init__(
                lambda s: r(s, 0.0, values), spec.interval, spec.closed,
                dr=lambda s: dr(s, 0.0, values), d2r=lambda s: d2r(s, 0.0, values),
                d3r=lambda s: d3r(s, 0.0, values), time_varying=False)

    @property
    def name(self) -> str:
        """The curve's name, a key of ``CURVES``."""
        return self._spec.name

    @property
    def spec(self) -> CurveSpec:
        """The curve's spec: formulas, interval, parameter names and defaults."""
        return self._spec

    @property
    def params(self) -> Mapping[str, float]:
        """Read-only map of every parameter name to its value (defaults filled in)."""
        return MappingProxyType(dict(zip(self._spec.defaults, self._values, strict=True)))

    @property
    def formula(self) -> tuple[int, tuple[float, ...]] | None:
        """``(code, values)`` of the compiled form of the formula
        (:func:`vfnav.curves._kernels.curve_derivatives`), or None for a formula with no
        compiled form. ``values`` are the parameters in the order of the spec's defaults."""
        return None if self._spec.code is None else (self._spec.code, self._values)

    def derivatives(self, s: np.ndarray, t: float = 0.0, order: int = 2) -> tuple[np.ndarray, ...]:
        if order not in (0, 1, 2, 3):
            raise expected("order", "be 0, 1, 2 or 3", order)
        s = np.asarray(s, dtype=np.float64)
        return self._every(s, t if self.time_varying else 0.0, self._values, order)

