"""Core types of the simulator: the model protocol, the policy step, stop reasons, the result."""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from vfnav._validation import as_points, expected

__all__ = [
    "Model",
    "ModelBase",
    "Step",
    "Policy",
    "StopReason",
    "SimResult",
    "rk4_step",
]


@runtime_checkable
class Model(Protocol):
    """A robot model with dynamics ``x' = f(t, x, u)``, ``u`` the applied input.

    Anything with these members can be simulated; :class:`ModelBase` gives ``step`` (RK4 with
    the input held) and ``check_state`` for free. Optional members that
    :func:`~vfnav.sim.simulate` uses when present: ``limit_input(u)`` (actuator limits of the
    robot), ``check_state(x, name)`` and ``diverged(x) -> str | None`` (limits beyond which the
    run stops as diverged); see :class:`ModelBase`.

    Attributes
    ----------
    state_dim : int
        Length of the state vector ``x``.
    input_dim : int
        Length of the input vector ``u``.
    """

    state_dim: int
    input_dim: int

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Time derivative of the state.

        Parameters
        ----------
        t : float
            Time, s.
        x : numpy.ndarray, shape (state_dim,)
            State.
        u : numpy.ndarray, shape (input_dim,)
            Applied input (command plus disturbance, after saturation).

        Returns
        -------
        numpy.ndarray, shape (state_dim,)
            ``dx/dt``.
        """
        ...

    def step(self, t: float, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Advance the state by ``dt`` with ``u`` held constant over the step.

        Parameters
        ----------
        t : float
            Time at the start of the step, s.
        x : numpy.ndarray, shape (state_dim,)
            State at ``t``.
        u : numpy.ndarray, shape (input_dim,)
            Applied input, held over ``[t, t + dt)`` (zero-order hold).
        dt : float
            Step length, s.

        Returns
        -------
        numpy.ndarray, shape (state_dim,)
            State at ``t + dt``.
        """
        ...

    def position(self, x: np.ndarray) -> np.ndarray:
        """The point that follows the curve.

        Parameters
        ----------
        x : numpy.ndarray, shape (..., state_dim)
            States.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            Positions (the control point for ground robots, joint angles for an arm).
        """
        ...


def rk4_step(
    f: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
    t: float,
    x: np.ndarray,
    u: np.ndarray,
    dt: float,
) -> np.ndarray:
    """One classical Runge-Kutta (RK4) step of ``x' = f(t, x, u)`` with ``u`` held.

    Parameters
    ----------
    f : callable
        Dynamics ``f(t, x, u) -> dx/dt``.
    t : float
        Time at the start of the step, s.
    x : numpy.ndarray, shape (state_dim,)
        State at ``t``.
    u : numpy.ndarray, shape (input_dim,)
        Input, constant over the step.
    dt : float
        Step length, s.

    Returns
    -------
    numpy.ndarray, shape (state_dim,)
        State at ``t + dt``; the local error is O(dt**5).
    """
    h = 0.5 * dt
    k1 = f(t, x, u)
    k2 = f(t + h, x + h * k1, u)
    k3 = f(t + h, x + h * k2, u)
    k4 = f(t + dt, x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


class ModelBase:
    """Base class of the built-in models: RK4 stepping and state checks.

    Subclasses set ``state_dim`` and ``input_dim`` and define ``derivative`` and ``position``;
    they may override ``step`` (exact integration) and ``limit_input`` (actuator limits that
    belong to the robot itself).

    Attributes
    ----------
    state_dim : int
        Length of the state vector.
    input_dim : int
        Length of the input vector.
    """

    state_dim: int
    input_dim: int

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Time derivative of the state; see :meth:`Model.derivative`.

        Parameters
        ----------
        t : float
            Time, s.
        x : numpy.ndarray, shape (state_dim,)
            State.
        u : numpy.ndarray, shape (input_dim,)
            Applied input.

        Returns
        -------
        numpy.ndarray, shape (state_dim,)
            ``dx/dt``.
        """
        raise NotImplementedError

    def position(self, x: np.ndarray) -> np.ndarray:
        """The point that follows the curve; see :meth:`Model.position`.

        Parameters
        ----------
        x : numpy.ndarray, shape (..., state_dim)
            States.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            Positions.
        """
        raise NotImplementedError

    def step(self, t: float, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Advance by ``dt`` with ``u`` held: one RK4 step of :meth:`derivative`.

        Parameters
        ----------
        t : float
            Time at the start of the step, s.
        x : numpy.ndarray, shape (state_dim,)
            State at ``t``.
        u : numpy.ndarray, shape (input_dim,)
            Applied input, held over the step.
        dt : float
            Step length, s.

        Returns
        -------
        numpy.ndarray, shape (state_dim,)
            State at ``t + dt``.
        """
        return rk4_step(self.derivative, t, x, u, dt)

    def limit_input(self, u: np.ndarray) -> np.ndarray:
        """Actuator limits of the robot itself (identity unless a model says otherwise).

        Parameters
        ----------
        u : numpy.ndarray, shape (input_dim,)
            Input after disturbance, saturation and failures.

        Returns
        -------
        numpy.ndarray, shape (input_dim,)
            The input the dynamics receive.
        """
        return u

    def diverged(self, x: np.ndarray) -> str | None:
        """Limits of the robot itself beyond which a run counts as diverged.

        :func:`vfnav.sim.simulate` calls this after every integration step (on a finite
        state) and stops with :attr:`StopReason.DIVERGED` when it returns a message; the
        generic position check (``divergence_radius``) applies as well. The default has no
        limits; a model with physical limits (a vehicle that spins up or speeds away, such
        as :class:`vfnav.adapters.rotorpy.RotorPyQuadcopter`) overrides it.

        Parameters
        ----------
        x : numpy.ndarray, shape (state_dim,)
            State after a step.

        Returns
        -------
        str or None
            Why the state is beyond the model's limits (which limit, by how much), or None.
        """
        return None

    def check_state(self, x: Any, name: str = "x0") -> np.ndarray:
        """Validate one state vector at the public boundary.

        Parameters
        ----------
        x : array_like, shape (state_dim,)
            Candidate state.
        name : str
            Argument name used in the error message.

        Returns
        -------
        numpy.ndarray, shape (state_dim,)
            A finite float64 copy.
        """
        a = as_points(x, self.state_dim, name)
        if a.ndim != 1:
            raise expected(name, f"have shape ({self.state_dim},)", a.shape)
        return a.copy()


@dataclass(frozen=True)
class Step:
    """What a policy returns each control period.

    Parameters
    ----------
    u : array_like, shape (input_dim,)
        Command for the next control period, held until the next call (zero-order hold).
    memory : Any, optional
        Explicit controller memory handed to the next call (e.g. the virtual parameter ``s_v``
        of (3.56), the previous closest parameter ``s*``). ``None`` by default.
    signals : Mapping[str, array_like or float], optional
        Per-step quantities to log (``D``, ``s*``, ``eta``, ``Phi``, ``tau`` ...); the same keys and
        shapes every call. :class:`SimResult` stacks them along a leading time axis.
    stop : bool, optional
        ``True`` ends the simulation after this call (reason
        :attr:`StopReason.STOPPED_BY_POLICY`), e.g. at the end of an open curve.
    blocked : bool, optional
        ``True`` ends the simulation after this call with :attr:`StopReason.BLOCKED`: the
        field says the way on is blocked (a gap narrower than the clearance allows), and the
        robot stopped before it.
    """

    u: Any
    memory: Any = None
    signals: Mapping[str, Any] = field(default_factory=dict)
    stop: bool = False
    blocked: bool = False


#: A policy ``policy(t, x, memory) -> Step``: time (s), state ``(state_dim,)`` and the memory of
#: the previous call (``memory0`` at the first call). A plain array is accepted as ``Step(u)``.
Policy = Callable[[float, np.ndarray, Any], "Step | np.ndarray"]


class StopReason(enum.Enum):
    """Why a simulation ended."""

    #: The requested duration was reached.
    FINISHED = "finished"
    #: The position norm exceeded ``divergence_radius``, or the model's own
    #: :meth:`~ModelBase.diverged` reported a limit exceeded.
    DIVERGED = "diverged"
    #: The state, or the command of the policy, was NaN or infinite.
    NON_FINITE = "non_finite"
    #: The policy returned ``Step(..., stop=True)``.
    STOPPED_BY_POLICY = "stopped_by_policy"
    #: The policy returned ``Step(..., blocked=True)``: the navigation field found no way on
    #: that keeps the clearance, and the robot stopped before the obstacles.
    BLOCKED = "blocked"


@dataclass(frozen=True)
class SimResult:
    """Trajectory of a fixed-step simulation, logged at the controller rate.

    Row ``k`` holds the state at ``t[k]`` and the command the policy issued there. The last row
    is the final state; at a normal end the policy is called once more there so that its command
    and signals are logged too (that command is never applied). After an early stop on the state
    (``DIVERGED``, ``NON_FINITE``) the last row holds the offending state and NaN commands and
    signals.

    Parameters
    ----------
    t : numpy.ndarray, shape (K,)
        Times, s.
    x : numpy.ndarray, shape (K, state_dim)
        States.
    u : numpy.ndarray, shape (K, input_dim)
        Input actually applied from ``t[k]`` (command plus disturbance, then saturation,
        failures and the model's own limits).
    u_command : numpy.ndarray, shape (K, input_dim)
        Command the policy asked for at ``t[k]``.
    signals : Mapping[str, numpy.ndarray]
        The policy's signals, each stacked to shape ``(K, ...)``.
    reason : StopReason
        Why the run ended.
    message : str
        Human-readable detail of the stop reason.
    model : Model
        The simulated model.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    u_command: np.ndarray
    signals: Mapping[str, np.ndarray]
    reason: StopReason
    message: str
    model: Any

    def position(self) -> np.ndarray:
        """Positions along the run, ``model.position(x)``.

        Returns
        -------
        numpy.ndarray, shape (K, n)
            The point that follows the curve at each logged time.
        """
        return self.model.position(self.x)

    @property
    def finished(self) -> bool:
        """``True`` when the run reached its full duration.

        Returns
        -------
        bool
            ``reason is StopReason.FINISHED``.
        """
        return self.reason is StopReason.FINISHED
