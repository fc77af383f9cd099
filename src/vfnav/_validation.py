"""Input checks at the public boundary, with one message template.

Every public function validates its arguments once, here, and hands checked
``float64`` arrays to the numerical kernels, which do not check again.
Messages follow one template: ``Expected `name` to <expectation>, got <what>``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "as_points",
    "as_finite_array",
    "as_positive",
    "as_nonnegative",
    "as_finite_scalar",
    "check_interval",
    "expected",
    "as_bool",
    "as_count",
    "MAX_POINTS",
    "MAX_COORDINATE",
]

#: Largest number of points (samples, vertices) a curve may be built with: beyond it the memory
#: (tens of bytes per point and per index level) and the build time stop being reasonable for
#: one curve, and such a request is far more likely a mistake (a unit slip in ``densify``).
MAX_POINTS = 10_000_000


#: Largest magnitude of a coordinate of a point: beyond about 1e154 the squared norms that every
#: distance is computed from overflow to infinity (a distance of a point of n coordinates up to
#: M from another is up to 2 M sqrt(n), its square 4 n M^2, finite for n up to 4e7 at M = 1e150).
#: No robot works at such coordinates; such an input is refused, not computed into a silent zero.
MAX_COORDINATE = 1e150


def _not_a_number(x: Any) -> bool:
    """Whether ``x`` is a bool or complex, which Python would silently take as a number."""
    return isinstance(x, (bool, np.bool_, complex, np.complexfloating))


def expected(name: str, expectation: str, got: Any) -> ValueError:
    """Return the ValueError of the project's single message template.

    Parameters
    ----------
    name : str
        Name of the offending argument, as the user wrote it.
    expectation : str
        What was expected, e.g. ``"have shape (..., 3)"``.
    got : Any
        What was received (a shape, a value, a short description).

    Returns
    -------
    ValueError
        ``Expected `name` to <expectation>, got <got>``.
    """
    return ValueError(f"Expected `{name}` to {expectation}, got {got}")


def as_finite_array(x: Any, name: str) -> np.ndarray:
    """Convert to a float64 array and reject NaN or infinite entries.

    Parameters
    ----------
    x : array_like
        Any numeric array.
    name : str
        Argument name used in the error message.

    Returns
    -------
    numpy.ndarray
        ``float64`` array with only finite values.
    """
    raw = np.asarray(x) if not isinstance(x, np.ndarray) else x
    if raw.dtype.kind == "c":
        raise expected(name, "be real (not complex)", f"dtype {raw.dtype}")
    try:
        a = np.asarray(raw, dtype=np.float64)
    except OverflowError as exc:
        raise expected(name, "contain only finite values", "an integer too large for a float"
                       ) from exc
    except (TypeError, ValueError) as exc:
        raise expected(name, "be a numeric array", type(x).__name__) from exc
    if not np.all(np.isfinite(a)):
        bad = int(np.size(a) - np.count_nonzero(np.isfinite(a)))
        raise expected(name, "contain only finite values", f"{bad} NaN or infinite value(s)")
    return a


def as_points(p: Any, dim: int | None, name: str = "p") -> np.ndarray:
    """Check an array of points of shape ``(..., dim)``.

    Parameters
    ----------
    p : array_like, shape (..., dim)
        Points, one per row of the last axis.
    dim : int or None
        Required size of the last axis; ``None`` accepts any size >= 1.
    name : str
        Argument name used in the error message.

    Returns
    -------
    numpy.ndarray, shape (..., dim)
        Finite ``float64`` array, every coordinate of magnitude at most
        :data:`MAX_COORDINATE`.
    """
    a = as_finite_array(p, name)
    if a.ndim == 0 or (dim is not None and a.shape[-1] != dim):
        want = f"(..., {dim})" if dim is not None else "(..., n)"
        raise expected(name, f"have shape {want}", a.shape)
    if a.size and not np.abs(a).max() <= MAX_COORDINATE:
        raise expected(name, f"have coordinates of magnitude at most {MAX_COORDINATE:g} (squared "
                       "distances overflow beyond)", f"{float(np.abs(a).max()):.3g}")
    return a


def as_finite_scalar(x: Any, name: str) -> float:
    """Check a finite real scalar.

    Parameters
    ----------
    x : float
        Candidate value.
    name : str
        Argument name used in the error message.

    Returns
    -------
    float
        The value as a Python float.
    """
    if _not_a_number(x):
        raise expected(name, "be a real number", repr(x))
    try:
        v = float(x)
    except OverflowError as exc:
        raise expected(name, "be finite", "an integer too large for a float") from exc
    except (TypeError, ValueError) as exc:
        raise expected(name, "be a real number", repr(x)) from exc
    if not np.isfinite(v):
        raise expected(name, "be finite", v)
    return v


def as_positive(x: Any, name: str) -> float:
    """Check a finite scalar ``> 0``.

    Parameters
    ----------
    x : float
        Candidate value.
    name : str
        Argument name used in the error message.

    Returns
    -------
    float
        The value as a Python float.
    """
    v = as_finite_scalar(x, name)
    if v <= 0.0:
        raise expected(name, "be > 0", v)
    return v


def as_nonnegative(x: Any, name: str) -> float:
    """Check a finite scalar ``>= 0``.

    Parameters
    ----------
    x : float
        Candidate value.
    name : str
        Argument name used in the error message.

    Returns
    -------
    float
        The value as a Python float.
    """
    v = as_finite_scalar(x, name)
    if v < 0.0:
        raise expected(name, "be >= 0", v)
    return v


def check_interval(interval: Any, name: str = "interval") -> tuple[float, float]:
    """Check a parameter interval ``(s0, s1)`` with ``s0 < s1``.

    Parameters
    ----------
    interval : tuple of float
        Start and end of the interval.
    name : str
        Argument name used in the error message.

    Returns
    -------
    tuple of float
        ``(s0, s1)``.
    """
    try:
        s0, s1 = interval
    except (TypeError, ValueError) as exc:
        raise expected(name, "be a pair (start, end)", repr(interval)) from exc
    s0 = as_finite_scalar(s0, f"{name}[0]")
    s1 = as_finite_scalar(s1, f"{name}[1]")
    if not s0 < s1:
        raise expected(name, "have start < end", (s0, s1))
    return s0, s1


def as_bool(x: Any, name: str) -> bool:
    """Check a flag: ``True`` or ``False`` (numpy's bool too), never a number or a string.

    Parameters
    ----------
    x : bool
        Candidate flag.
    name : str
        Argument name used in the error message.

    Returns
    -------
    bool
        The flag.
    """
    if not isinstance(x, (bool, np.bool_)):
        raise expected(name, "be True or False", repr(x))
    return bool(x)


def as_count(x: Any, name: str, low: int, high: int = MAX_POINTS) -> int:
    """Check an integer count ``low <= x <= high`` (of an integer type: not a bool, not a float).

    Parameters
    ----------
    x : int
        Candidate count.
    name : str
        Argument name used in the error message.
    low : int
        Smallest allowed value.
    high : int
        Largest allowed value (default :data:`MAX_POINTS`).

    Returns
    -------
    int
        The count.
    """
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)):
        raise expected(name, "be an integer", repr(x))
    if not low <= int(x) <= high:
        raise expected(name, f"be an integer in [{low}, {high}]", int(x))
    return int(x)
