"""Bounded input disturbances: callables ``d(t, x) -> (dim,)`` added to a model's input.

:func:`vfnav.sim.simulate` adds ``d(t, x)`` to the command at every integration step (then
saturation and failures apply). Each disturbance here is a deterministic function of ``t``
(and ``x`` where it says so): the same seed gives the same run.

The quadcopter's disturbances of Chapter 4 are bounded separately, ``|delta_tau| <= Delta_tau``
and ``|delta_omega| <= Delta_omega``: compose them with :class:`PerChannel`, e.g.::

    PerChannel(4, [(slice(1, 4), RandomBounded(0.65, dim=3, seed=1))])   # delta_omega

and pass the thesis' force ``delta_tau`` (a world-frame vector in (4.1b)) to
``Quadcopter(force_disturbance=RandomBounded(0.008, dim=3, seed=2))``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from vfnav._validation import as_bool, as_finite_array, as_nonnegative, as_positive, expected

__all__ = ["Disturbance", "Constant", "RandomBounded", "WorstCase", "PerChannel"]

#: Slack, in hold intervals, in ``floor(t / hold)``: a time computed as ``k * dt`` that should
#: sit exactly on a hold boundary is not pushed into the previous interval by rounding.
_HOLD_SLACK = 1e-9


class Disturbance(Protocol):
    """A disturbance: ``d(t, x) -> (dim,)``, added to the input of a model."""

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """Evaluate the disturbance.

        Parameters
        ----------
        t : float
            Time, s.
        x : numpy.ndarray, shape (state_dim,)
            Current state.

        Returns
        -------
        numpy.ndarray, shape (dim,)
            Disturbance, in the units of the input it is added to.
        """
        ...


def _as_dim(dim: Any, name: str = "dim") -> int:
    if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
        raise expected(name, "be an integer >= 1", repr(dim))
    return int(dim)


class Constant:
    """A constant disturbance.

    Parameters
    ----------
    vector : array_like, shape (dim,)
        The disturbance, in the units of the input.
    """

    def __init__(self, vector: Any) -> None:
        v = as_finite_array(vector, "vector")
        if v.ndim != 1 or v.size == 0:
            raise expected("vector", "have shape (dim,)", v.shape)
        self.vector = v
        self.dim = v.size

    def __repr__(self) -> str:
        return f"Constant({self.vector.tolist()})"

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """Return the constant vector.

        Parameters
        ----------
        t : float
            Time, s (unused).
        x : numpy.ndarray
            State (unused).

        Returns
        -------
        numpy.ndarray, shape (dim,)
            A copy of ``vector``.
        """
        return self.vector.copy()


class RandomBounded:
    """Random disturbance with ``|d| <= bound``, piecewise constant over hold intervals.

    On ``[k hold, (k + 1) hold)`` the value is a fixed random vector drawn from the generator
    seeded with ``(seed, k)``: uniform in the ball of radius ``bound`` (or on its sphere). It is
    a pure function of ``t``, whatever order it is called in.

    Parameters
    ----------
    bound : float
        Norm bound >= 0 (``Delta_tau``, ``Delta_omega`` ...), in the units of the input.
    dim : int, optional
        Size of the disturbance vector (default 1).
    seed : int, optional
        Seed >= 0 of the random generator (default 0).
    hold : float, optional
        Time over which one value is held, s (> 0, default 0.1).
    on_sphere : bool, optional
        Draw on the sphere ``|d| = bound`` instead of in the ball (default ``False``).
    """

    def __init__(
        self,
        bound: float,
        dim: int = 1,
        *,
        seed: int = 0,
        hold: float = 0.1,
        on_sphere: bool = False,
    ) -> None:
        self.bound = as_nonnegative(bound, "bound")
        self.dim = _as_dim(dim)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise expected("seed", "be an integer >= 0", repr(seed))
        self.seed = int(seed)
        self.hold = as_positive(hold, "hold")
        self.on_sphere = as_bool(on_sphere, "on_sphere")
        self._key: int | None = None
        self._value = np.zeros(self.dim)

    def __repr__(self) -> str:
        return (
            f"RandomBounded(bound={self.bound}, dim={self.dim}, seed={self.seed}, "
            f"hold={self.hold}, on_sphere={self.on_sphere})"
        )

    def _draw(self, k: int) -> np.ndarray:
        rng = np.random.default_rng([self.seed, 0 if k >= 0 else 1, abs(k)])
        g = rng.standard_normal(self.dim)
        norm = float(np.linalg.norm(g))
        while norm == 0.0:  # probability zero; keeps the direction well defined
            g = rng.standard_normal(self.dim)
            norm = float(np.linalg.norm(g))
        radius = self.bound if self.on_sphere else self.bound * rng.random() ** (1.0 / self.dim)
        return (radius / norm) * g

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """Evaluate the disturbance at time ``t``.

        Parameters
        ----------
        t : float
            Time, s.
        x : numpy.ndarray
            State (unused).

        Returns
        -------
        numpy.ndarray, shape (dim,)
            The value of the hold interval containing ``t``, norm <= ``bound``.
        """
        k = math.floor(t / self.hold + _HOLD_SLACK)
        if k != self._key:  # cache of the last interval: a pure function, computed once per hold
            self._value = self._draw(k)
            self._key = k
        return self._value.copy()


class WorstCase:
    """Disturbance of norm ``bound`` along a direction chosen from the time and state.

    Useful to push a closed loop towards its ultimate bound, e.g. a direction that points away
    from the curve.

    Parameters
    ----------
    direction_fn : callable
        ``direction_fn(t, x) -> (dim,)``; only its direction matters. A zero vector gives a zero
        disturbance.
    bound : float
        Norm of the disturbance >= 0, in the units of the input.
    """

    def __init__(
        self, direction_fn: Callable[[float, np.ndarray], Any], bound: float
    ) -> None:
        if not callable(direction_fn):
            raise expected("direction_fn", "be callable (t, x) -> (dim,)", repr(direction_fn))
        self.direction_fn = direction_fn
        self.bound = as_nonnegative(bound, "bound")

    def __repr__(self) -> str:
        return f"WorstCase({self.direction_fn!r}, bound={self.bound})"

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """Evaluate the disturbance.

        Parameters
        ----------
        t : float
            Time, s.
        x : numpy.ndarray, shape (state_dim,)
            State.

        Returns
        -------
        numpy.ndarray, shape (dim,)
            ``bound * d / |d|`` with ``d = direction_fn(t, x)`` (zero where ``d = 0``).
        """
        d = np.asarray(self.direction_fn(t, x), dtype=np.float64)
        norm = float(np.linalg.norm(d))
        if norm == 0.0 or not np.isfinite(norm):
            return np.zeros_like(d)
        return (self.bound / norm) * d


class PerChannel:
    """Compose disturbances that act on separate channels of one input vector.

    Channels no part names stay zero; two parts may not share a channel.

    Parameters
    ----------
    dim : int
        Size of the full input vector (``4`` for the quadcopter's ``[tau, omega]``).
    parts : sequence of (channels, disturbance)
        ``channels`` is an int, a slice or a sequence of ints into the input vector;
        ``disturbance`` is a callable ``(t, x) -> (len(channels),)``.
    """

    def __init__(
        self,
        dim: int,
        parts: Sequence[tuple[int | slice | Sequence[int], Callable[[float, np.ndarray], Any]]],
    ) -> None:
        self.dim = _as_dim(dim)
        used: set[int] = set()
        checked: list[tuple[np.ndarray, Callable[[float, np.ndarray], Any]]] = []
        for i, part in enumerate(parts):
            try:
                channels, fn = part
            except (TypeError, ValueError) as exc:
                raise expected(f"parts[{i}]", "be a pair (channels, disturbance)", part) from exc
            if isinstance(channels, (list, tuple, np.ndarray)):
                channels = np.asarray(channels)
            try:
                idx = np.atleast_1d(np.arange(self.dim)[channels])
            except (IndexError, TypeError) as exc:
                raise expected(
                    f"parts[{i}]", f"name channels in 0..{self.dim - 1}", repr(channels)
                ) from exc
            if idx.size == 0:
                raise expected(f"parts[{i}]", "name at least one channel", channels)
            if used & set(idx.tolist()) or len(set(idx.tolist())) != idx.size:
                raise expected(f"parts[{i}]", "use channels no other part uses", channels)
            if not callable(fn):
                raise expected(f"parts[{i}]", "hold a callable disturbance", repr(fn))
            used |= set(idx.tolist())
            checked.append((idx, fn))
        self.parts = tuple(checked)

    def __repr__(self) -> str:
        inner = ", ".join(f"({idx.tolist()}, {fn!r})" for idx, fn in self.parts)
        return f"PerChannel({self.dim}, [{inner}])"

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """Evaluate every part and place it in its channels.

        Parameters
        ----------
        t : float
            Time, s.
        x : numpy.ndarray, shape (state_dim,)
            State.

        Returns
        -------
        numpy.ndarray, shape (dim,)
            The composed disturbance.
        """
        out = np.zeros(self.dim)
        for idx, fn in self.parts:
            val = np.asarray(fn(t, x), dtype=np.float64).reshape(-1)
            if val.size != idx.size:
                raise expected(
                    "parts", f"return {idx.size} value(s) for channels {idx.tolist()}", val.size
                )
            out[idx] = val
        return out
