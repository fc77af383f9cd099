"""Obstacles: the contouring field ``Psi`` (3.65)-(3.70) and the navigation field ``F`` (3.72).

With the closest obstacle point ``x_o*`` (3.61), the distance vector ``D_o = x - x_o*`` (3.62)
and the distance ``D_o`` (3.63), the contouring field converges to the set ``S_o`` at distance
``lambda`` from the obstacles (3.64) and moves along it:

    D_lambda = D_o - lambda D_o / D_o                                       (3.65)
    Psi_G = -G(D_lambda) D_lambda / D_lambda                                (3.66)
    T_lambda = Pi A / ||Pi A||,  Pi = I - grad D_lambda grad D_lambda^T     (3.67)
    Psi_H = H(D_lambda) T_lambda                                            (3.68)
    Psi_T = -Pi_{T_lambda} dD_lambda/dt                                     (3.69)
    Psi = eta Psi_G + eta Psi_H + Psi_T,  ||Psi|| = v_r                     (3.70)

and the navigation field switches between the original field ``Phi`` (3.30) and ``Psi``:

    F = Phi                                  if D_o^T Phi >= 0 or D_o > D_in0
    F = v_r normalize(theta Phi + (1 - theta) Psi)   if D_o^T Phi < 0, D_in <= D_o <= D_in0
    F = Psi                                  if D_o^T Phi < 0, D_o < D_in          (3.72)

with ``theta = (D_o - D_in) / (D_in0 - D_in)`` (3.71). :class:`NavigationField` has the
interface of :class:`vfnav.VectorField` (``dim``, ``evaluate``, ``evaluate_local``,
``derivatives_from`` ...), so every controller of :mod:`vfnav.control` accepts it.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Iterable
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from .._validation import as_finite_scalar, as_points, as_positive, expected
from ..obstacles import (
    Box,
    Capsule,
    Obstacle,
    ObstacleClosest,
    ObstacleSet,
    PointCloud,
    Polygon,
    Sphere,
)
from ._field import FieldRecord, VectorField
from .gains import Gain

__all__ = ["NavigationField", "NavigationRecord", "ContourRecord", "ContourPass",
           "NavigationMode", "contouring_field", "PI_A_RTOL", "BLEND_RTOL", "MEMBER_HYSTERESIS",
           "BLOCK_MARGIN"]

#: ``Pi A`` counts as vanished, and the fallback direction is used for ``T_lambda``, where
#: ``||Pi A|| <= PI_A_RTOL * v_r`` (the thesis leaves this case open, Section 3.4.2). With
#: ``A = Phi`` it happens where the original field points straight at (or away from) the
#: closest obstacle point, e.g. a robot approaching head-on an obstacle centred on the curve.
PI_A_RTOL = 1e-9

#: Where ``||theta Phi + (1 - theta) Psi|| <= BLEND_RTOL * v_r`` the blend of (3.72) cannot be
#: normalized (``Psi = -Phi`` at ``theta = 1/2``); ``Psi`` is used there instead.
BLEND_RTOL = 1e-9

#: Spatial step of the central differences of :meth:`NavigationField.jacobian`, relative to the
#: size of the curve (as in :class:`vfnav.VectorField`).
_FD_SPACE = 1e-6
#: Time step of the central differences of :meth:`NavigationField.time_derivative`, s.
_FD_TIME = 1e-5
#: Fallback axes of more than 2D are replaced by a coordinate axis where their projection on
#: the level set of ``D_o`` is shorter than this.
_AXIS_MIN = 0.1

#: During an obstacle pass the member of an :class:`~vfnav.obstacles.ObstacleSet` being
#: contoured is kept until another one is nearer by more than ``MEMBER_HYSTERESIS * lambda``,
#: so that two members at nearly the same distance do not alternate from step to step.
MEMBER_HYSTERESIS = 0.05
#: Members other than the contoured one count as near within ``(1 + BLOCK_MARGIN) * lambda``:
#: ``F`` may not point towards a near member (it slides along its clearance instead), and where
#: no such direction is left the robot is blocked (see :meth:`NavigationField._keep_clear`).
#: The margin (1.5 cm for lambda = 0.3 m) covers the travel of one control step (1 cm at
#: 0.5 m/s and 50 Hz), so the stop comes before the clearance is crossed; gaps narrower than
#: ``2 (1 + BLOCK_MARGIN) lambda`` block.
BLOCK_MARGIN = 0.05
#: A committed direction whose projection on the level set of ``D_o`` is shorter than this is
#: not used (``Pi A`` decides, as without a pass).
_REF_MIN = 1e-6

_AUXILIARY = ("field", "tangent")
_STATIC_KINDS = (Sphere, Box, Capsule, Polygon, PointCloud)


def _time_varying(ob: Obstacle | None) -> bool:
    """Whether an obstacle set may move (unknown kinds are assumed to)."""
    if ob is None or isinstance(ob, _STATIC_KINDS):
        return False
    if isinstance(ob, ObstacleSet):
        return any(_time_varying(m) for m in ob.members)
    return True   # Moving, and any kind this module does not know


def _members(ob: Obstacle) -> tuple[Obstacle, ...] | None:
    """The members of an obstacle set of several, or None (one obstacle, or a set of one)."""
    if isinstance(ob, ObstacleSet) and len(ob) > 1:
        return ob.members
    return None


def _pick(recs: list[ObstacleClosest], k: np.ndarray) -> ObstacleClosest:
    """The query of member ``k`` (shape ``...``) at each point, as an obstacle set's query."""
    if k.size and np.all(k == k.flat[0]):              # one member for all (one point)
        return replace(recs[int(k.flat[0])], index=k.astype(np.intp))
    out: dict[str, Any] = {}
    for f in fields(ObstacleClosest):
        if f.name == "index":
            continue
        a = np.stack([np.asarray(getattr(r, f.name)) for r in recs])
        idx = k.reshape((1,) + k.shape + (1,) * (a.ndim - 1 - k.ndim))
        out[f.name] = np.take_along_axis(a, idx, axis=0)[0]
    return ObstacleClosest(index=k.astype(np.intp), **out)


def _closest_of(ob: Obstacle, P: np.ndarray, t: float, index: np.ndarray) -> ObstacleClosest:
    """The query of ``ob`` at flat points ``P`` on the members ``index`` (one per point)."""
    members = _members(ob)
    if members is None:
        return ob.closest(P, t)
    return _pick([mb.closest(P, t) for mb in members], np.asarray(index))


class NavigationMode(enum.IntEnum):
    """Which case of (3.72) gives the navigation field."""

    PHI = 0
    """The original field ``Phi``: no obstacle near, or moving away from it."""
    BLEND = 1
    """The normalized convex combination of ``Phi`` and ``Psi`` (``D_in <= D_o <= D_in0``)."""
    PSI = 2
    """The contouring field ``Psi`` (``D_o < D_in``)."""


@dataclass(frozen=True)
class ContourRecord:
    """The contouring field ``Psi`` (3.65)-(3.70) at query points; leading shape ``...``.

    Attributes
    ----------
    velocity : numpy.ndarray, shape (..., n)
        ``Psi`` (3.70), units/s; ``||Psi|| = v_r`` (zeros where there is no obstacle).
    distance : numpy.ndarray, shape (...)
        ``D_lambda = |D_o - lambda|``, the distance to ``S_o`` (3.64), units (inside an obstacle
        ``lambda`` plus the depth).
    vector : numpy.ndarray, shape (..., n)
        ``D_lambda`` (3.65), units: it points away from ``S_o`` (out of the obstacle beyond
        ``lambda``, into it closer than ``lambda``).
    tangent : numpy.ndarray, shape (..., n)
        ``T_lambda`` (3.67), unit, orthogonal to ``D_lambda``.
    convergent : numpy.ndarray, shape (..., n)
        ``eta Psi_G`` (3.66), units/s.
    traversal : numpy.ndarray, shape (..., n)
        ``eta Psi_H`` (3.68), units/s.
    feedforward : numpy.ndarray, shape (..., n)
        ``Psi_T`` (3.69), units/s (zeros for static obstacles).
    eta : numpy.ndarray, shape (...)
        Normalization factor of (3.70), units/s.
    G : numpy.ndarray, shape (...)
        ``G(D_lambda)``.
    fallback : numpy.ndarray of bool, shape (...)
        True where ``Pi A`` vanished and ``T_lambda`` is the fallback direction.
    speed_ok : numpy.ndarray of bool, shape (...)
        False where the obstacle moves faster than ``v_r`` along the normal (``||Psi_T|| >=
        v_r``) and ``Psi`` is the clipped feed-forward alone.
    held : numpy.ndarray of bool, shape (...)
        True where ``T_lambda`` is the committed direction of the pass and not that of
        ``Pi A`` (see :class:`ContourPass`).
    """

    velocity: np.ndarray
    distance: np.ndarray
    vector: np.ndarray
    tangent: np.ndarray
    convergent: np.ndarray
    traversal: np.ndarray
    feedforward: np.ndarray
    eta: np.ndarray
    G: np.ndarray
    fallback: np.ndarray
    speed_ok: np.ndarray
    held: np.ndarray


@dataclass(frozen=True, eq=False)
class ContourPass:
    """One obstacle pass, carried from one control step to the next (a controller's memory).

    A pass starts at the first step where ``F`` contours (mode blend or ``Psi``) and ends where
    the robot leaves the influence of the obstacle it contours (``D_o > D_in0``). During it the
    member of an obstacle set is kept (:data:`MEMBER_HYSTERESIS`) and the turning direction is
    kept: ``T_lambda`` is the direction of ``Pi A`` unless that points against the previous
    step's ``T_lambda``, and then the projection of the previous ``T_lambda`` (in 2D: the side
    chosen when the pass started is never left). This changes the thesis' (3.67), whose
    ``T_lambda`` follows ``A`` wherever it points: with ``A = Phi`` it flips from side to side
    across the line where ``Phi`` points at the obstacle, and a robot stalls there.

    Attributes
    ----------
    member : int
        Index of the member of the obstacle set contoured (-1 for a single obstacle).
    tangent : numpy.ndarray, shape (n,)
        ``T_lambda`` of the last step, unit.
    """

    member: int
    tangent: np.ndarray


@dataclass(frozen=True)
class NavigationRecord:
    """The navigation field ``F`` (3.72) and its parts at query points; leading shape ``...``.

    It carries the names of :class:`vfnav.FieldRecord` that controllers and their logs read
    (``velocity``, ``distance``, ``s``, ``eta``, ``unique``, ``feedforward``), so it can stand
    in for one.

    Attributes
    ----------
    velocity : numpy.ndarray, shape (..., n)
        ``F`` (3.72), units/s; ``||F|| = v_r``.
    mode : numpy.ndarray of int, shape (...)
        Case of (3.72): 0 ``Phi``, 1 blend, 2 ``Psi`` (:class:`NavigationMode`).
    distance : numpy.ndarray, shape (...)
        ``D``, distance to the curve (3.4), units.
    s : numpy.ndarray, shape (...)
        Closest curve parameter ``s*`` used by ``Phi`` (feed it back for a local search).
    eta : numpy.ndarray, shape (...)
        ``eta`` of the original field (3.29).
    unique : numpy.ndarray of bool, shape (...)
        Whether the closest curve point was unique.
    feedforward : numpy.ndarray, shape (..., n)
        ``Phi_T`` of the original field (3.26); ``Psi_T`` is ``psi.feedforward``.
    obstacle_distance : numpy.ndarray, shape (...)
        ``D_o`` (3.63), units: 0 inside an obstacle, ``inf`` where there is none.
    obstacle_vector : numpy.ndarray, shape (..., n)
        ``D_o = x - x_o*`` (3.62), units (zeros where there is no obstacle).
    obstacle_point : numpy.ndarray, shape (..., n)
        ``x_o*`` (3.61), units (``x`` itself where there is no obstacle).
    obstacle_index : numpy.ndarray of int, shape (...)
        Member of an :class:`vfnav.obstacles.ObstacleSet` that is nearest (-1 for a single
        obstacle or none).
    theta : numpy.ndarray, shape (...)
        ``theta`` of (3.71), clipped to [0, 1].
    phi : FieldRecord
        The original field ``Phi`` (3.30) and its parts.
    psi : ContourRecord
        The contouring field ``Psi`` (3.70) with ``A`` the auxiliary field.
    fallback : numpy.ndarray of bool, shape (...)
        True where ``F`` uses ``Psi`` (mode 1 or 2) and ``T_lambda`` is the fallback direction
        because ``Pi A`` vanished.
    blend_degenerate : numpy.ndarray of bool, shape (...)
        True where the blend could not be normalized and ``Psi`` was used.
    obstacle_closest : ObstacleClosest or None
        The obstacle query behind the record (None without obstacles).
    obstacle : Obstacle or None
        The obstacle set queried (the one returned by a callable ``obstacles``), reused by the
        derivatives.
    blocked : numpy.ndarray of bool, shape (...)
        True where the robot is blocked (:data:`BLOCK_MARGIN`): ``F`` is zero there.
    contour : ContourPass or None
        The pass after this step, to give to the next query of a single point (None outside a
        pass and for several points).
    reference : numpy.ndarray or None, shape (n,)
        The committed direction used at this step (the ``tangent`` of the pass given).
    """

    velocity: np.ndarray
    mode: np.ndarray
    distance: np.ndarray
    s: np.ndarray
    eta: np.ndarray
    unique: np.ndarray
    feedforward: np.ndarray
    obstacle_distance: np.ndarray
    obstacle_vector: np.ndarray
    obstacle_point: np.ndarray
    obstacle_index: np.ndarray
    theta: np.ndarray
    phi: FieldRecord
    psi: ContourRecord
    fallback: np.ndarray
    blend_degenerate: np.ndarray
    obstacle_closest: ObstacleClosest | None
    obstacle: Obstacle | None
    blocked: np.ndarray
    contour: ContourPass | None = None
    reference: np.ndarray | None = None


# ---------------------------------------------------------------------- the contouring field
def _fallback_tangent(nhat: np.ndarray, axis: np.ndarray | None) -> np.ndarray:
    """A unit vector orthogonal to ``nhat`` (flat ``(m, n)``): the turning direction.

    2D without an axis: ``nhat`` turned by +90 degrees, so the obstacle is contoured
    counter-clockwise. Otherwise the projection of ``axis`` (default the last coordinate axis,
    up in 3D: the robot goes over) on the level set of ``D_o``, or of the coordinate axis with
    the longest projection where that of ``axis`` is too short.
    """
    m, n = nhat.shape
    if n == 2 and axis is None:
        return np.stack([-nhat[:, 1], nhat[:, 0]], axis=-1)
    a = np.eye(n)[-1] if axis is None else axis
    proj = a[None, :] - (nhat @ a)[:, None] * nhat
    norm = np.linalg.norm(proj, axis=-1)
    short = norm < _AXIS_MIN
    if np.any(short):
        k = np.argmin(np.abs(nhat[short]), axis=-1)        # the most orthogonal axis
        e = np.eye(n)[k]
        alt = e - np.sum(e * nhat[short], axis=-1, keepdims=True) * nhat[short]
        proj[short] = alt
        norm[short] = np.linalg.norm(alt, axis=-1)
    return proj / norm[:, None]


def contouring_field(obstacle: ObstacleClosest, A: Any, lam: float, speed: float, gain: Gain,
                     fallback_axis: Any = None, reference: Any = None) -> ContourRecord:
    """The contouring field ``Psi`` (3.65)-(3.70) from an obstacle query and an auxiliary field.

    The unit normal and the signed distance of the query are used, so the field is defined
    inside an obstacle too (it points out) and where ``D_o = 0``. The feed-forward (3.69) is
    written with the sign of (3.26), ``Psi_T = -Pi_{T_lambda} dD_lambda/dt``, so that the robot
    moves with an obstacle that comes towards it (the thesis prints (3.69) without the minus).

    Where ``Pi A`` vanishes (``||Pi A|| <= PI_A_RTOL * v_r``; the thesis leaves the case open)
    ``T_lambda`` is the fallback direction, flagged in ``fallback``: in 2D without an axis the
    normal ``D_o / D_o`` turned by +90 degrees (counter-clockwise contour); otherwise the
    projection of ``fallback_axis`` (default the last coordinate axis, ``+z`` in 3D, so the
    robot goes over the obstacle) on the level set of ``D_o``.

    Parameters
    ----------
    obstacle : ObstacleClosest
        Closest obstacle points, leading shape ``...``.
    A : array_like, shape (..., n)
        Auxiliary field ``A`` of (3.67), units/s (the original field ``Phi`` in (3.72)).
    lam : float
        ``lambda``, the contouring distance (3.64), units (> 0).
    speed : float
        ``v_r``, units/s.
    gain : Gain
        G-type function of ``D_lambda``.
    fallback_axis : array_like, shape (n,), optional
        Turning direction where ``Pi A`` vanishes (see above).
    reference : array_like, shape (..., n), optional
        The committed direction of an obstacle pass (:class:`ContourPass`): where ``Pi A``
        points against its projection ``Pi reference``, or vanishes, ``T_lambda`` is
        ``Pi reference`` normalized instead (flagged in ``held``).

    Returns
    -------
    ContourRecord
        ``Psi`` and its parts with the leading shape of the query.
    """
    nrm = np.asarray(obstacle.normal, dtype=np.float64)
    n = nrm.shape[-1]
    lead = nrm.shape[:-1]
    A = np.broadcast_to(np.asarray(A, dtype=np.float64), lead + (n,))
    axis = None if fallback_axis is None else np.asarray(fallback_axis, dtype=np.float64)
    ref = (None if reference is None else
           np.broadcast_to(np.asarray(reference, dtype=np.float64), lead + (n,)).reshape(-1, n))
    out = _contour_flat(nrm.reshape(-1, n), np.reshape(obstacle.signed_distance, -1),
                        np.reshape(obstacle.distance, -1),
                        np.reshape(obstacle.velocity, (-1, n)), A.reshape(-1, n),
                        float(lam), float(speed), gain, axis, ref)
    return ContourRecord(**{k: v.reshape(lead + v.shape[1:]) for k, v in out.items()})


def _contour_flat(nhat: np.ndarray, sd: np.ndarray, D_o: np.ndarray, x_o_dot: np.ndarray,
                  A: np.ndarray, lam: float, speed: float, gain: Gain,
                  axis: np.ndarray | None, ref: np.ndarray | None = None
                  ) -> dict[str, np.ndarray]:
    """(3.65)-(3.70) on flat arrays; see :func:`contouring_field`."""
    e = sd - lam                                   # signed distance to S_o
    D_lam = np.abs(e)
    grad = np.where(e[:, None] < 0, -nhat, nhat)   # grad D_lambda = D_lambda / D_lambda
    vec = e[:, None] * nhat                        # D_lambda (3.65)
    G = gain(D_lam)
    H = np.sqrt(np.maximum(1.0 - G * G, 0.0))
    PiA = A - np.sum(A * nhat, axis=-1, keepdims=True) * nhat      # (3.67): Pi = I - n n^T
    pn = np.linalg.norm(PiA, axis=-1)
    fallback = pn <= PI_A_RTOL * speed
    T_lam = PiA / np.where(fallback, 1.0, pn)[:, None]
    held = np.zeros(len(pn), dtype=bool)
    if ref is not None:                            # the committed direction of the pass
        Pr = ref - np.sum(ref * nhat, axis=-1, keepdims=True) * nhat
        prn = np.linalg.norm(Pr, axis=-1)
        held = (prn > _REF_MIN) & (fallback | (np.sum(PiA * Pr, axis=-1) < 0))
        T_lam[held] = Pr[held] / prn[held, None]
        fallback = fallback & ~held
    if np.any(fallback):
        T_lam[fallback] = _fallback_tangent(nhat[fallback], axis)
    # dD_lambda/dt at fixed x: dD_o/dt = -x_o_dot; the normal part of D_lambda moves with it
    # and its direction turns with the tangential part of dD_o/dt / D_o.
    outside = D_o > 0
    tang = x_o_dot - np.sum(x_o_dot * nhat, axis=-1, keepdims=True) * nhat
    w = x_o_dot - np.where(outside, lam / np.where(outside, D_o, 1.0), 0.0)[:, None] * tang
    psi_t = w - np.sum(w * T_lam, axis=-1, keepdims=True) * T_lam     # (3.69), w = -dD_l/dt
    u = -G[:, None] * grad + H[:, None] * T_lam                          # unit (G^2 + H^2 = 1)
    b = np.sum(u * psi_t, axis=-1)
    ft2 = np.sum(psi_t * psi_t, axis=-1)
    ft = np.sqrt(ft2)
    speed_ok = ft < speed
    eta = np.where(speed_ok, -b + np.sqrt(np.maximum(b * b + speed**2 - ft2, 0.0)), 0.0)
    psi_t_used = np.where(speed_ok[:, None], psi_t,
                          psi_t * (speed / np.where(ft > 0, ft, 1.0))[:, None])
    conv = -(eta * G)[:, None] * grad
    trav = (eta * H)[:, None] * T_lam
    return {"velocity": conv + trav + psi_t_used, "distance": D_lam, "vector": vec,
            "tangent": T_lam, "convergent": conv, "traversal": trav, "feedforward": psi_t_used,
            "eta": eta, "G": G, "fallback": fallback, "speed_ok": speed_ok, "held": held}


# ---------------------------------------------------------------------- the navigation field
class NavigationField:
    """The collision-free navigation field ``F`` of (3.72): follow the curve, contour obstacles.

    Parameters
    ----------
    field : VectorField
        The original field ``Phi`` (3.30).
    obstacles : Obstacle, iterable of Obstacle, callable or None
        The obstacle set ``O``: one obstacle (an :class:`~vfnav.obstacles.ObstacleSet` for
        several), an iterable of obstacles (made a set), or a callable ``obstacles(t, p) ->
        Obstacle or None`` called once per query with the time (s) and the query points as
        given (shape ``(..., n)``, one point ``(n,)`` for a robot): for obstacles known only
        through a sensor, e.g. ``lambda t, p: scanner.scan([*p, 0.0], world, t)
        .as_point_cloud()``. None (or a callable returning None) means no obstacle: ``F = Phi``.
    lam : float
        ``lambda``, the distance at which obstacles are contoured (3.64), units (> 0; above the
        robot's safety radius).
    D_in : float
        Distance below which the contouring field acts alone (3.72), units (> ``lam``).
    D_in0 : float
        Distance below which the transition starts (3.71)-(3.72), units (>= ``D_in``);
        ``D_in0 = D_in`` suppresses the blend.
    gain : Gain, optional
        G-type function of ``D_lambda`` for ``Psi``; the original field's gain by default.
    auxiliary : {"tangent", "field"} or callable
        The auxiliary field ``A`` of (3.67) that chooses the direction of contour.
        ``"tangent"`` (default): ``A = T*``, the curve's unit tangent at the closest point in
        the direction of travel (what the thesis' own ROS library ``vectorfield_stack``
        does). ``"field"``: ``A = Phi``, as (3.72) prescribes. A callable ``A(p, t) -> (...,
        n)`` for anything else. See the notes for when each is safe: the default differs from
        (3.72) because ``"tangent"`` is safe whether or not the obstacle pass is carried.
    fallback_axis : array_like, shape (n,), optional
        Turning direction where ``Pi A`` vanishes; see :func:`contouring_field` (default: a
        counter-clockwise contour in 2D, over the obstacle (``+z``) in 3D).
    commit_side : bool, optional
        Whether a query given the previous step's pass keeps its side and member (default
        True; see the notes). False ignores every pass: the thesis' (3.72) at each step, e.g.
        to show where ``A = Phi`` stalls.

    Notes
    -----
    The approach test ``D_o^T Phi < 0`` of (3.72) is evaluated with the unit outward normal of
    the obstacle query, which has the sign of ``D_o`` outside and is still defined inside an
    obstacle (where ``D_o = 0``), and the distance thresholds with the signed distance (negative
    inside), so a robot inside an obstacle is driven out by ``Psi``.

    ``F`` is only piecewise smooth: it jumps where ``D_o^T Phi`` changes sign inside
    ``D_in0``, and at ``D_o = D_in`` when ``D_in0 = D_in``. :meth:`jacobian` and
    :meth:`time_derivative` are central differences of ``F`` (the original field kept on the
    branch of the record's closest point through its own derivatives, the obstacle set of the
    record queried again; see :meth:`derivatives_from`), exact to ``O(h^2)`` inside each
    piece; they are meaningless across a switch.

    Obstacle passes (a change to the thesis). A robot's controller carries a
    :class:`ContourPass` from step to step (:meth:`evaluate` and :meth:`evaluate_local` take
    the previous record's ``contour``; the controllers of :mod:`vfnav.control` keep it in their
    memory): the side of the contour is chosen when the pass starts and kept until the robot
    leaves the obstacle's influence (``D_o > D_in0``), and so is the member of an obstacle set
    (until another is nearer by :data:`MEMBER_HYSTERESIS` ``lambda``). Queries without a pass
    (``contour=None``, several points) are the thesis' (3.72).

    When each ``auxiliary`` is safe. With ``A = Phi`` and an obstacle on the curve, the direction
    of ``T_lambda`` near the point of ``S_o`` where ``Phi`` points at the obstacle is decided by
    a competition between the convergence of ``Phi`` back to the curve and the curvature of
    ``S_o``: for ``G = (2/pi) atan(k_f D)`` and a circle of radius ``rho = R + lambda`` around
    the centre of a disc of radius ``R`` centred on the curve, ``T_lambda`` turns back towards
    that point when ``(2/pi) k_f rho > 1`` (``k_f rho > pi/2``, e.g. 2.5 or 4), and a robot
    that reaches ``S_o`` near it without a pass stays there for good (``T_lambda`` flips from
    side to side). So ``"field"`` is safe only where the pass is carried (the committed side
    never turns back), or where ``k_f rho <= pi/2``. ``"tangent"`` has no such point (the
    curve's tangent does not turn back towards the curve) and goes round with or without a
    pass; it is the default.

    Narrow gaps (a change to the thesis). With an obstacle set, ``F`` is kept clear of the
    members other than the contoured one (:data:`BLOCK_MARGIN`): it slides along a near
    member's clearance, and where no direction keeps every near member at ``lambda`` (a gap
    narrower than about ``2 lambda``) ``F = 0`` and the record's ``blocked`` is set; the
    controllers' policies then stop the simulation with
    :attr:`vfnav.sim.StopReason.BLOCKED`. (3.72) alone takes the robot through such a gap,
    below its clearance. A point cloud is one obstacle: a gap inside one cloud is not
    detected.

    Examples
    --------
    >>> import numpy as np
    >>> from vfnav import VectorField, curves, gains
    >>> from vfnav.field import NavigationField
    >>> from vfnav.obstacles import Sphere
    >>> phi = VectorField(curves.named("circle", radius=2.0), speed=1.0, gain=gains.atan(1.0))
    >>> nav = NavigationField(phi, Sphere([2.0, 0.0], 0.3), lam=0.4, D_in=0.6, D_in0=0.8)
    >>> rec = nav.evaluate([2.0, -0.8])
    >>> int(rec.mode), round(float(np.linalg.norm(rec.velocity)), 12)
    (2, 1.0)
    """

    def __init__(
        self,
        field: VectorField,
        obstacles: Obstacle | Iterable[Obstacle] | Callable[[float, np.ndarray], Any] | None,
        lam: float,
        D_in: float,
        D_in0: float,
        *,
        gain: Gain | None = None,
        auxiliary: str | Callable[[np.ndarray, float], Any] = "tangent",
        fallback_axis: Any = None,
        commit_side: bool = True,
    ) -> None:
        if not isinstance(field, VectorField):
            raise TypeError(f"Expected `field` to be a vfnav VectorField, got "
                            f"{type(field).__name__}")
        self.field = field
        if obstacles is None or isinstance(obstacles, Obstacle):
            self._obstacles: Any = obstacles
        elif callable(obstacles):
            self._obstacles = obstacles
        else:
            try:
                members = list(obstacles)
            except TypeError as exc:
                raise TypeError("Expected `obstacles` to be an Obstacle, an iterable of them, a "
                                f"callable (t, p) -> Obstacle or None, got "
                                f"{type(obstacles).__name__}") from exc
            self._obstacles = ObstacleSet(members) if members else None
        if isinstance(self._obstacles, Obstacle) and self._obstacles.dim != field.dim:
            raise expected("obstacles", f"have dim {field.dim} (the field's)",
                           self._obstacles.dim)
        self.lam = as_positive(lam, "lam")
        self.D_in = as_positive(D_in, "D_in")
        if not self.D_in > self.lam:
            raise expected("D_in", f"be > lam = {self.lam:g} (Section 3.4.2)", self.D_in)
        self.D_in0 = as_positive(D_in0, "D_in0")
        if self.D_in0 < self.D_in:
            raise expected("D_in0", f"be >= D_in = {self.D_in:g}", self.D_in0)
        if gain is None:
            if not isinstance(field.gain, Gain):
                raise TypeError("The field's gain depends on more than D; give `gain`, a G-type "
                                "function of D_lambda for the contouring field")
            gain = field.gain
        if not isinstance(gain, Gain):
            raise TypeError(f"Expected `gain` to be a vfnav Gain, got {type(gain).__name__}")
        self.gain = gain
        if isinstance(auxiliary, str):
            if auxiliary not in _AUXILIARY:
                raise TypeError(f"Unknown auxiliary {auxiliary!r}; expected 'field', 'tangent' "
                                "or a callable A(p, t)")
        elif not callable(auxiliary):
            raise TypeError("Expected `auxiliary` to be 'field', 'tangent' or a callable A(p, t),"
                            f" got {type(auxiliary).__name__}")
        self.auxiliary = auxiliary
        if not isinstance(commit_side, (bool, np.bool_)):
            raise expected("commit_side", "be True or False", repr(commit_side))
        self.commit_side = bool(commit_side)
        if fallback_axis is None:
            self.fallback_axis = None
        else:
            ax = as_points(fallback_axis, field.dim, "fallback_axis").reshape(-1)
            if ax.shape != (field.dim,) or not np.linalg.norm(ax) > 0:
                raise expected("fallback_axis", f"be a non-zero vector of shape ({field.dim},)",
                               ax)
            self.fallback_axis = ax / np.linalg.norm(ax)
        pts = field.curve.sample(256)[1]
        self._h = _FD_SPACE * max(1.0, float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))))

    @property
    def dim(self) -> int:
        """Dimension of the space."""
        return self.field.dim

    @property
    def speed(self) -> float:
        """``v_r``, units/s."""
        return self.field.speed

    @property
    def curve(self) -> Any:
        """The original field's curve."""
        return self.field.curve

    def obstacles_at(self, p: Any, t: float = 0.0) -> Obstacle | None:
        """The obstacle set used for a query at ``(p, t)``.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points, units.
        t : float
            Time, s.

        Returns
        -------
        Obstacle or None
            The fixed obstacle set, or what the callable ``obstacles(t, p)`` returns.
        """
        ob = self._obstacles
        if ob is None or isinstance(ob, Obstacle):
            return ob
        got = ob(t, p)
        if got is None:
            return None
        if not isinstance(got, Obstacle):
            raise TypeError(f"Expected `obstacles(t, p)` to return an Obstacle or None, got "
                            f"{type(got).__name__}")
        if got.dim != self.dim:
            raise expected("obstacles(t, p)", f"have dim {self.dim}", got.dim)
        return got

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, p: Any, t: float = 0.0, previous: Any = None, *,
                 contour: ContourPass | None = None) -> NavigationRecord:
        """The navigation field (3.72) and its parts, with the global closest curve point.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points, units.
        t : float
            Time, s.
        previous : array_like, shape (..., n), optional
            Previous velocity for the original field's tie-break at points with several
            closest points (:meth:`vfnav.VectorField.evaluate`).
        contour : ContourPass, optional
            The pass of the previous step (the previous record's ``contour``), applied to
            every point; None starts without one (the thesis' (3.72)).

        Returns
        -------
        NavigationRecord
            Record with the leading shape of ``p``.
        """
        phi = self.field.evaluate(p, t, previous)       # checks p, t and previous
        p, t = np.asarray(p, dtype=np.float64), float(t)
        return self._compose(p, t, phi, self.obstacles_at(p, t), self._check_pass(contour))

    def evaluate_local(self, p: Any, s_previous: Any, t: float = 0.0,
                       window: float | None = None, *, contour: ContourPass | None = None
                       ) -> NavigationRecord:
        """The navigation field with the closest curve point searched near ``s_previous`` (5.1).

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points, units.
        s_previous : array_like, shape (...)
            Previous closest curve parameter (feed the record's ``s`` back).
        t : float
            Time, s.
        window : float, optional
            Half width of the search window, in the curve's parameter.
        contour : ContourPass, optional
            The pass of the previous step; see :meth:`evaluate`.

        Returns
        -------
        NavigationRecord
            Record with the leading shape of ``p``.
        """
        phi = self.field.evaluate_local(p, s_previous, t, window)  # checks its arguments
        p, t = np.asarray(p, dtype=np.float64), float(t)
        return self._compose(p, t, phi, self.obstacles_at(p, t), self._check_pass(contour))

    def _check_pass(self, contour: Any) -> ContourPass | None:
        if contour is None or not self.commit_side:
            return None
        if not isinstance(contour, ContourPass):
            raise expected("contour", "be the ContourPass of a previous record, or None",
                           type(contour).__name__)
        if np.shape(contour.tangent) != (self.dim,) or not np.all(np.isfinite(contour.tangent)):
            raise expected("contour.tangent", f"be a finite vector of shape ({self.dim},)",
                           np.shape(contour.tangent))
        return contour

    def velocity(self, p: Any, t: float = 0.0) -> np.ndarray:
        """The navigation field ``F(x, t)`` (3.72).

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points, units.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            ``F``, units/s.
        """
        return self.evaluate(p, t).velocity

    def _auxiliary(self, p: np.ndarray, t: float, phi: FieldRecord) -> np.ndarray:
        if self.auxiliary == "field":
            return phi.velocity
        if self.auxiliary == "tangent":
            return phi.tangent
        A = np.asarray(self.auxiliary(p, t), dtype=np.float64)  # type: ignore[operator]
        try:
            return np.broadcast_to(A, p.shape)
        except ValueError as exc:
            raise expected("auxiliary(p, t)", f"return shape {p.shape}", A.shape) from exc

    def _compose(self, p: np.ndarray, t: float, phi: FieldRecord, ob: Obstacle | None,
                 contour: ContourPass | None = None) -> NavigationRecord:
        n = self.dim
        lead = p.shape[:-1]
        Phi = np.asarray(phi.velocity)
        falses = np.zeros(lead, dtype=bool)
        if ob is None:
            zeros = np.zeros(lead + (n,))
            psi = ContourRecord(
                velocity=zeros, distance=np.full(lead, np.inf), vector=zeros, tangent=zeros,
                convergent=zeros, traversal=zeros, feedforward=zeros, eta=np.zeros(lead),
                G=np.ones(lead), fallback=falses, speed_ok=np.ones(lead, dtype=bool),
                held=falses)
            return NavigationRecord(
                velocity=Phi, mode=np.zeros(lead, dtype=np.int64), distance=phi.distance,
                s=phi.s, eta=phi.eta, unique=phi.unique, feedforward=phi.feedforward,
                obstacle_distance=np.full(lead, np.inf), obstacle_vector=zeros,
                obstacle_point=p.copy(), obstacle_index=np.full(lead, -1, dtype=np.int64),
                theta=np.ones(lead), phi=phi, psi=psi, fallback=falses, blend_degenerate=falses,
                obstacle_closest=None, obstacle=None, blocked=falses)
        members = _members(ob)
        if members is None:
            oc, recs = ob.closest(p, t), None
        else:
            recs = [m.closest(p, t) for m in members]
            sd = np.stack([np.asarray(r.signed_distance) for r in recs])
            k = np.argmin(sd, axis=0)                   # the nearest member (3.61)
            if contour is not None and 0 <= contour.member < len(recs):
                kept = contour.member                   # the pass keeps its member
                k = np.where(np.take_along_axis(sd, k[None], 0)[0]
                             < sd[kept] - MEMBER_HYSTERESIS * self.lam, k, kept)
            oc = _pick(recs, np.asarray(k))
        ref = None if contour is None else np.asarray(contour.tangent, dtype=np.float64)
        F, mode, theta, psi, degenerate = self._mix(Phi, self._auxiliary(p, t, phi), oc, ref)
        blocked = falses
        if recs is not None:
            F, blocked = self._keep_clear(F, recs, np.asarray(oc.index))
        new_pass = None
        if self.commit_side and lead == () and float(oc.signed_distance) <= self.D_in0 and (
                contour is not None or int(mode) != NavigationMode.PHI):
            new_pass = ContourPass(int(oc.index), np.array(psi.tangent, dtype=np.float64))
        return NavigationRecord(
            velocity=F, mode=mode, distance=phi.distance, s=phi.s, eta=phi.eta,
            unique=phi.unique, feedforward=phi.feedforward,
            obstacle_distance=np.asarray(oc.distance), obstacle_vector=np.asarray(oc.vector),
            obstacle_point=np.asarray(oc.point), obstacle_index=np.asarray(oc.index),
            theta=theta, phi=phi, psi=psi,
            fallback=psi.fallback & (mode != NavigationMode.PHI), blend_degenerate=degenerate,
            obstacle_closest=oc, obstacle=ob, blocked=blocked, contour=new_pass, reference=ref)

    def _keep_clear(self, F: np.ndarray, recs: list[ObstacleClosest], k: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """``F`` kept clear of the members other than the contoured one: ``(F, blocked)``.

        Where ``F`` points towards another member within ``(1 + BLOCK_MARGIN) lambda``, it is
        projected on that member's level set (the robot slides along its clearance) and scaled
        back to ``v_r``; where the slid direction still points towards a member within that
        distance (the contoured one included), or vanishes, there is no way on that keeps the
        clearance: ``F = 0`` and ``blocked``. Without this, a robot between two members whose
        gap is narrower than ``2 lambda`` goes through it, the nearest member alternating.
        """
        n = self.dim
        lead = F.shape[:-1]
        near_lim = (1.0 + BLOCK_MARGIN) * self.lam
        sd = [np.reshape(r.signed_distance, -1) for r in recs]
        kk = np.reshape(k, -1)
        if not any(np.any((kk != j) & (d <= near_lim)) for j, d in enumerate(sd)):
            return F, np.zeros(lead, dtype=bool)        # no other member near: F as it is
        u = np.array(F, dtype=np.float64).reshape(-1, n)
        nr = [np.reshape(r.normal, (-1, n)) for r in recs]
        slid = np.zeros(len(u), dtype=bool)
        for j in range(len(recs)):
            d = np.sum(u * nr[j], axis=-1)
            fix = (kk != j) & (sd[j] <= near_lim) & (d < 0)
            u[fix] -= d[fix, None] * nr[j][fix]
            slid |= fix
        un = np.linalg.norm(u, axis=-1)
        ok = un > BLEND_RTOL * self.speed
        for j in range(len(recs)):
            into = np.sum(u * nr[j], axis=-1) < -BLEND_RTOL * self.speed
            ok &= ~((sd[j] <= near_lim) & into)
        blocked = slid & ~ok
        out = np.where(slid[:, None], self.speed * u / np.where(ok, un, 1.0)[:, None],
                       np.reshape(F, (-1, n)))
        out[blocked] = 0.0
        return out.reshape(lead + (n,)), blocked.reshape(lead)

    def _mix(self, Phi: np.ndarray, A: np.ndarray, oc: ObstacleClosest,
             reference: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, ContourRecord, np.ndarray]:
        """``Psi`` (3.70) and the cases of (3.72): ``(F, mode, theta, psi, degenerate)``."""
        v = self.speed
        psi = contouring_field(oc, A, self.lam, v, self.gain, self.fallback_axis, reference)
        nhat = np.asarray(oc.normal)
        sd = np.asarray(oc.signed_distance)
        approach = np.sum(nhat * Phi, axis=-1) < 0          # D_o^T Phi < 0
        band = self.D_in0 > self.D_in
        theta = (np.clip((sd - self.D_in) / (self.D_in0 - self.D_in), 0.0, 1.0) if band
                 else np.where(sd < self.D_in, 0.0, 1.0))                       # (3.71)
        mode = np.where(~approach | (sd > self.D_in0), NavigationMode.PHI,
                        np.where(sd < self.D_in, NavigationMode.PSI,
                                 NavigationMode.BLEND if band else NavigationMode.PHI))
        mode = np.asarray(mode, dtype=np.int64)
        Psi = psi.velocity
        mix = theta[..., None] * Phi + (1.0 - theta)[..., None] * Psi
        mn = np.linalg.norm(mix, axis=-1)
        degenerate = (mode == NavigationMode.BLEND) & (mn <= BLEND_RTOL * v)
        blend = v * mix / np.where(mn > BLEND_RTOL * v, mn, 1.0)[..., None]
        F = np.where((mode == NavigationMode.PHI)[..., None], Phi,
                     np.where(((mode == NavigationMode.PSI) | degenerate)[..., None], Psi, blend))
        return F, mode, np.asarray(theta, dtype=np.float64), psi, degenerate

    # ------------------------------------------------------------------ derivatives
    def derivatives_from(self, p: Any, t: float, record: NavigationRecord
                         ) -> tuple[np.ndarray, np.ndarray]:
        """Jacobian and ``dF/dt`` at points whose record is known (no new global query).

        Central differences of ``F`` (3.72) in space (step ``h``, about ``1e-6`` times the
        curve's size) and time. At the perturbed points the obstacle set of the record is
        queried again exactly (a scanned obstacle is not scanned again, so its motion is
        unknown to ``dF/dt``), while the original field stays on the branch of the record's
        closest point through its first-order expansion ``Phi(x + h e_j) = Phi + h J_Phi e_j``,
        with ``J_Phi`` and ``dPhi/dt`` from :meth:`vfnav.VectorField.derivatives_from` (the
        expansion's error is ``O(h^2)``, that of the central difference itself). The auxiliary
        field is expanded the same way (``A = T*`` with Lemma 3, ``dT*/dx = dT/ds ds*/dx``);
        a callable ``A`` is evaluated at the perturbed points. ``F`` is only piecewise smooth
        (see the class notes): the differences are those of the piece at ``p``. Within ``h`` of
        a switch (a change of mode, or of the side of ``Psi``) the one-sided difference on
        ``p``'s side is used, so the Jacobian stays that of the piece (bounded) instead of the
        ``O(1/h)`` of a difference across the jump; a direction with a switch on both sides
        gets a zero column.

        Parameters
        ----------
        p : array_like, shape (..., n)
            The query points of ``record``, units.
        t : float
            Time of ``record``, s.
        record : NavigationRecord
            The navigation field at ``p``.

        Returns
        -------
        J : numpy.ndarray, shape (..., n, n)
            ``dF/dx``, 1/s.
        dF_dt : numpy.ndarray, shape (..., n)
            ``dF/dt`` at fixed ``x``, units/s^2.
        """
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        if not isinstance(record, NavigationRecord) or np.shape(record.s) != p.shape[:-1]:
            raise expected("record", f"be the NavigationRecord of `p` (leading shape "
                           f"{p.shape[:-1]})", type(record).__name__)
        return self._derivs(p, t, record)

    def _tangent_derivatives(self, t: float, phi: FieldRecord
                             ) -> tuple[np.ndarray, np.ndarray]:
        """``dT*/dx`` (Lemma 3 in any parameter) and ``dT*/dt`` of the travel tangent, flat."""
        n = self.dim
        c = self.field.curve
        s = np.reshape(phi.s, -1)
        Dv = np.reshape(phi.vector, (-1, n))
        T_travel = np.reshape(phi.tangent, (-1, n))
        _, d1, d2 = c.evaluate(s, t, 2)
        sp = np.linalg.norm(d1, axis=-1)
        T0 = d1 / sp[:, None]
        sign = np.sign(np.sum(T_travel * T0, axis=-1))
        omega = sp**2 - np.sum(d2 * Dv, axis=-1)                    # |r'|^2 Omega (3.16)
        ok = omega > 0
        ds_dx = np.where(ok[:, None], d1 / np.where(ok, omega, 1.0)[:, None], 0.0)   # (3.15)
        dT_ds = (d2 - np.sum(d2 * T0, axis=-1, keepdims=True) * T0) / sp[:, None]
        dT_dx = sign[:, None, None] * dT_ds[:, :, None] * ds_dx[:, None, :]
        if not c.time_varying:
            return dT_dx, np.zeros_like(T0)
        # Moving curve: the tangent on the branch at t +- h (a local search from s).
        h = _FD_TIME * max(1.0, abs(t))
        q = np.reshape(phi.point, (-1, n)) + Dv
        tp = c.closest_near(q, s, t + h).tangent
        tm = c.closest_near(q, s, t - h).tangent
        return dT_dx, sign[:, None] * (tp - tm) / (2 * h)

    def _derivs(self, p: np.ndarray, t: float, rec: NavigationRecord
                ) -> tuple[np.ndarray, np.ndarray]:
        n = self.dim
        lead = p.shape[:-1]
        J_phi, dphi = self.field.derivatives_from(p, t, rec.phi)
        ob = rec.obstacle
        if ob is None:
            return J_phi, dphi
        q = p.reshape(-1, n)
        m = q.shape[0]
        Phi = np.reshape(rec.phi.velocity, (-1, n))
        Jf = J_phi.reshape(m, n, n)
        dpf = dphi.reshape(m, n)
        A0 = dA = dAt = None
        if self.auxiliary == "tangent":
            A0 = np.reshape(rec.phi.tangent, (-1, n))
            dA, dAt = self._tangent_derivatives(t, rec.phi)
        # Space: the 2n points q +- h e_j, stacked as (2, n, m, n).
        h = self._h
        E = h * np.eye(n)
        pts = np.concatenate([q[None] + E[:, None, :], q[None] - E[:, None, :]])
        step = np.moveaxis(Jf, -1, 0) * h                          # (n, m, n): h J e_j
        Phi_p = np.concatenate([Phi[None] + step, Phi[None] - step])
        if self.auxiliary == "field":
            A_p = Phi_p
        elif self.auxiliary == "tangent":
            stepA = np.moveaxis(dA, -1, 0) * h
            A_p = np.concatenate([A0[None] + stepA, A0[None] - stepA])
        else:
            A_p = np.asarray(self.auxiliary(pts.reshape(-1, n), t),  # type: ignore[operator]
                             dtype=np.float64).reshape(pts.shape)
        idx = np.reshape(rec.obstacle_index, -1)       # the member of the record's pass
        ref = rec.reference
        oc = _closest_of(ob, pts.reshape(-1, n), t, np.broadcast_to(idx, (2, n, m)).reshape(-1))
        F, mode, _, psi, _ = self._mix(Phi_p.reshape(-1, n), A_p.reshape(-1, n), oc, ref)
        F = F.reshape(2, n, m, n)
        # The piece of F at p: the stencil points in the mode of p and, where Psi enters, on
        # the same side of the obstacle. Across a switch (a jump of F) the central difference
        # is O(1/h); the one-sided difference on p's side is used there, and a column whose
        # both sides are off the piece (within h of two switches) is zero.
        if self.auxiliary == "field":
            A_c = Phi
        elif self.auxiliary == "tangent":
            A_c = A0
        else:
            A_c = self._auxiliary(q, t, rec.phi)
        F_c, mode_c, _, psi_c, _ = self._mix(Phi, A_c, _closest_of(ob, q, t, idx), ref)
        side = np.sum(np.reshape(psi.tangent, (2, n, m, n)) * np.reshape(psi_c.tangent,
                                                                          (m, n)), axis=-1)
        on_piece = (np.reshape(mode, (2, n, m)) == mode_c) & (
            (mode_c == NavigationMode.PHI) | (side > 0.0))
        central = (F[0] - F[1]) / (2 * h)
        forward = (F[0] - F_c[None]) / h
        backward = (F_c[None] - F[1]) / h
        plus, minus = on_piece[0][..., None], on_piece[1][..., None]
        D = np.where(plus & minus, central,
                     np.where(plus, forward, np.where(minus, backward, 0.0)))
        J = np.moveaxis(D, 0, -1)                                  # (m, n, n)
        # Time: F at t +- ht with the original field expanded in time.
        if self.field.curve.time_varying or _time_varying(ob):
            ht = _FD_TIME * max(1.0, abs(t))
            Fs = []
            for sgn in (1.0, -1.0):
                Phi_t = Phi + sgn * ht * dpf
                if self.auxiliary == "field":
                    A_t = Phi_t
                elif self.auxiliary == "tangent":
                    A_t = A0 + sgn * ht * dAt
                else:
                    A_t = self._auxiliary(q, t + sgn * ht, rec.phi)
                Fs.append(self._mix(Phi_t, A_t, _closest_of(ob, q, t + sgn * ht, idx), ref)[0])
            dt = (Fs[0] - Fs[1]) / (2 * ht)
        else:
            dt = np.zeros((m, n))           # nothing moves: F does not depend on t
        stopped = np.reshape(rec.blocked, -1)           # F = 0 there: the robot holds still
        J[stopped], dt[stopped] = 0.0, 0.0
        return J.reshape(lead + (n, n)), dt.reshape(lead + (n,))

    def derivatives(self, p: Any, t: float = 0.0
                    ) -> tuple[NavigationRecord, np.ndarray, np.ndarray]:
        """The record, the Jacobian and ``dF/dt`` at once, sharing one query.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points, units.
        t : float
            Time, s.

        Returns
        -------
        record : NavigationRecord
            As :meth:`evaluate`.
        J : numpy.ndarray, shape (..., n, n)
            As :meth:`jacobian`.
        dF_dt : numpy.ndarray, shape (..., n)
            As :meth:`time_derivative`.
        """
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        rec = self.evaluate(p, t)
        J, dt = self._derivs(p, t, rec)
        return rec, J, dt

    def jacobian(self, p: Any, t: float = 0.0) -> np.ndarray:
        """Jacobian ``dF/dx`` by branch-keeping central differences (see :meth:`derivatives_from`).

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points, units.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (..., n, n)
            ``J[..., i, j] = dF_i / dx_j``, 1/s.
        """
        return self.derivatives(p, t)[1]

    def time_derivative(self, p: Any, t: float = 0.0) -> np.ndarray:
        """Partial time derivative ``dF/dt`` at fixed ``x`` (central differences).

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points, units.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            ``dF/dt``, units/s^2.
        """
        return self.derivatives(p, t)[2]
