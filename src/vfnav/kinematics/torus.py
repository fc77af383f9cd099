"""Angles on the torus: wrapping and the smallest periodic difference (Appendix B).

A revolute joint angle ``theta`` and ``theta + 2 pi k`` are the same configuration, so the joint
space of an ``n``-joint arm is the ``n``-torus.  Rezende (2022), Appendix B, measures distance there
by the per-component periodic distance ``D_S(theta, T) = min_k |theta - k T|`` (B.3), summed in
squares inside the distance of (B.4).  :func:`torus_difference` returns the *signed* version of
that minimiser, ``theta - k*(theta, T) T`` with ``k*`` of (B.5), so ``abs(torus_difference(a, b,
T)) == D_S(a - b, T)``.

Both functions are pure and broadcast over leading axes; they follow the ``(..., n)`` rule of
``docs/conventions.md``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from vfnav._validation import as_finite_array, expected

__all__ = ["TWO_PI", "wrap_to_pi", "torus_difference"]

#: Period of a revolute joint angle (rad).
TWO_PI: float = 2.0 * np.pi


def wrap_to_pi(q: ArrayLike) -> np.ndarray:
    """Wrap angles to the half-open interval ``[-pi, pi)``.

    Parameters
    ----------
    q : array_like, shape (...)
        Angles in radians, any shape.

    Returns
    -------
    numpy.ndarray, shape (...)
        ``q - 2 pi k`` with the integer ``k`` that puts each entry in ``[-pi, pi)``.
    """
    a = as_finite_array(q, "q")
    return (a + np.pi) % TWO_PI - np.pi


def torus_difference(a: ArrayLike, b: ArrayLike, periods: ArrayLike = TWO_PI) -> np.ndarray:
    """Smallest signed difference ``a - b`` modulo ``periods``, componentwise (B.3)-(B.5).

    For each component ``i`` this is ``d_i - k_i T_i`` with ``d_i = a_i - b_i`` and the integer
    ``k_i = k*_S(d_i, T_i)`` of (B.5) that minimises ``|d_i - k_i T_i|``; its absolute value is
    ``D_S(d_i, T_i)`` of (B.3), and ``sum_i D_S(a_i - r_i(s), T_i)**2`` is the summand of the
    torus distance (B.4).  At the tie ``rem(d_i, T_i) = T_i / 2``, where (B.5) allows either
    choice, the result is ``-T_i / 2``: results lie in ``[-T_i / 2, T_i / 2)``.

    Parameters
    ----------
    a : array_like, shape (..., n)
        First point (joint angles, rad, or any periodic coordinate).
    b : array_like, shape (..., n)
        Second point, broadcast against ``a``.
    periods : array_like, shape (n,) or scalar, optional
        Period ``T_i > 0`` of each component (rad); defaults to ``2 pi`` for all.

    Returns
    -------
    numpy.ndarray, shape broadcast(a, b)
        The smallest signed difference, in ``[-T_i / 2, T_i / 2)`` per component.
    """
    aa = as_finite_array(a, "a")
    bb = as_finite_array(b, "b")
    T = as_finite_array(periods, "periods")
    if T.ndim > 1:
        raise expected("periods", "be a scalar or have shape (n,)", T.shape)
    if np.any(T <= 0.0):
        raise expected("periods", "be > 0 componentwise", T)
    try:
        np.broadcast_shapes(aa.shape, bb.shape, T.shape)
    except ValueError as exc:
        got = f"shapes {aa.shape}, {bb.shape}, {T.shape}"
        raise expected("a, b and periods", "broadcast together", got) from exc
    d = aa - bb
    return d - T * np.floor(d / T + 0.5)
