"""What a policy sees of the state: a pose stream sampled at its own rate, velocity estimated.

The ESPcopter rig of Section 5.2.4 (Fig. 5.11) measured the pose by motion capture at 180 Hz,
estimated the velocity from it on the ground computer and sent commands at 90 Hz over Wi-Fi
with a delay of a few milliseconds. :class:`Measurement` describes the first two effects for
:func:`vfnav.sim.simulate` (its ``delay`` argument is the third): the policy gets the state
sampled at the last measurement instant, with its velocity either exact or estimated by the
ROS node's own pose-stream filter (:class:`vfnav.adapters.ros.VelocityEstimator`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from vfnav._validation import expected

__all__ = ["Measurement"]

#: Largest position dimension whose velocity the pose-stream filter estimates (it works on
#: 3-vectors; a planar position is padded with a zero).
_MAX_ESTIMATED_DIM = 3


@dataclass(frozen=True)
class Measurement:
    """A pose stream at ``rate`` Hz; the velocity in the state exact or estimated from it.

    Parameters
    ----------
    rate : float
        Measurement rate, Hz (> 0); ``1 / rate`` must be an integer multiple of the simulation
        step (checked by :func:`vfnav.sim.simulate`).
    velocity : {"exact", "estimated"}, optional
        ``"exact"`` (default): the sampled state as it is. ``"estimated"``: its velocity entries
        (the model's ``velocity_slice``) are replaced by the estimate of
        :class:`vfnav.adapters.ros.VelocityEstimator` from the sampled positions.
    time_constant : float, optional
        Time constant of that estimate's low-pass filter, s (>= 0; default 0.02, the ROS
        node's).
    """

    rate: float
    velocity: str = "exact"
    time_constant: float = 0.02

    def __post_init__(self) -> None:
        try:
            rate = float(self.rate)
        except (TypeError, ValueError) as exc:
            raise expected("measurement.rate", "be a number of Hz", repr(self.rate)) from exc
        if not (math.isfinite(rate) and rate > 0.0):
            raise expected("measurement.rate", "be finite and > 0 Hz", self.rate)
        if self.velocity not in ("exact", "estimated"):
            raise expected("measurement.velocity", "be 'exact' or 'estimated'",
                           repr(self.velocity))
        tc = float(self.time_constant)
        if not (math.isfinite(tc) and tc >= 0.0):
            raise expected("measurement.time_constant", "be finite and >= 0 s",
                           self.time_constant)
        object.__setattr__(self, "rate", rate)
        object.__setattr__(self, "time_constant", tc)

    @property
    def period(self) -> float:
        """Time between two measurements, s."""
        return 1.0 / self.rate

    def observer(self, model: Any) -> Callable[[float, np.ndarray], np.ndarray]:
        """A fresh ``observe(t, x) -> x_seen`` for one run of ``model``.

        Parameters
        ----------
        model : vfnav.sim.Model
            The robot model; for ``velocity="estimated"`` it must have a ``velocity_slice``
            (the entries of its state that are the velocity of its ``position``, at most 3D).

        Returns
        -------
        callable
            Called once per measurement with the true state; returns the state the policy
            sees (a new array). Each call of this method starts a new velocity filter.

        Raises
        ------
        ValueError
            ``velocity="estimated"`` for a model without a velocity in its state.
        """
        if self.velocity == "exact":
            return lambda t, x: x.copy()
        sl = getattr(model, "velocity_slice", None)
        if not isinstance(sl, slice):
            raise expected("measurement.velocity", "be 'exact' for a model without a velocity "
                           "in its state (no velocity_slice)", type(model).__name__)
        from vfnav.adapters.ros import VelocityEstimator

        estimator = VelocityEstimator(self.time_constant)

        def observe(t: float, x: np.ndarray) -> np.ndarray:
            p = np.asarray(model.position(x), dtype=np.float64)
            d = p.shape[0]
            if d > _MAX_ESTIMATED_DIM:
                raise expected("measurement.velocity", "be 'exact' for positions of more than "
                               f"{_MAX_ESTIMATED_DIM} dimensions", d)
            p3 = np.zeros(_MAX_ESTIMATED_DIM)
            p3[:d] = p
            seen = x.copy()
            seen[sl] = estimator.update(t, p3)[:d]
            return seen

        return observe
