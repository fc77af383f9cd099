"""The geometry of a scenario's figures: curve samples, obstacles, arrow grids; the field plot.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import registry as R
from . import schema as S
from .build import BuiltRun, singular_set
from .errors import ScenarioError
from .loader import expand_runs
from .records import Geometry, Trace

__all__ = ["scenario_geometry", "sample_curve", "field_data"]

#: Samples of a curve drawn in figures.
CURVE_SAMPLES = 800
#: Arrows per side of the 2D quiver grid.
QUIVER_SIDE = 21
#: Cells per side of the grid on which the regions of (3.72) are drawn.
REGIONS_SIDE = 160


def _snapshot_times(scn: S.Scenario) -> list[float]:
    T = scn.time.duration
    if scn.outputs.snapshots and max(scn.outputs.snapshots) <= T + 1e-9:
        return [float(s) for s in scn.outputs.snapshots]
    n = len(scn.outputs.snapshots) if scn.outputs.snapshots else 4
    return [round(T * f, 2) for f in ((0.15, 0.5, 1.0) if n == 3 else (0.08, 0.2, 0.5, 1.0))]


def scenario_geometry(scn: S.Scenario, built: list[BuiltRun], traces: list[Trace]
                      ) -> Geometry:
    """What the figures of a scenario draw besides the traces.

    Parameters
    ----------
    scn : Scenario
        The scenario as run.
    built : list of BuiltRun
        Its runs.
    traces : list of Trace
        Every simulated start (the arrow grids cover their paths).

    Returns
    -------
    Geometry
        Curve samples, obstacles, gates, singular sets, arrow grids and the rest.
    """
    curves_: dict[str, np.ndarray] = {}
    curve_at: dict[str, dict[float, np.ndarray]] = {}
    obst: dict[str, list[dict[str, Any]]] = {}
    sing: dict[str, np.ndarray] = {}
    quiv: dict[str, tuple[np.ndarray, ...]] = {}
    regions: dict[str, tuple[np.ndarray, ...]] = {}
    T = scn.time.duration
    tv = any(b.curve.time_varying for b in built)
    frame_times = list(np.linspace(0.0, T, scn.outputs.frames))
    for b in built:
        lab = b.config.label
        c = b.curve
        curves_[lab] = sample_curve(c, 0.0)
        if c.time_varying:
            times = sorted(set(_snapshot_times(scn)) | set(frame_times))
            curve_at[lab] = {float(t): sample_curve(c, float(t), 400) for t in times}
        obst[lab] = [R.obstacle_geometry(o, frame_times) for o in b.obstacle_specs]
        if b.singular is not None:
            sing[lab] = b.singular
        if c.dim == 2:
            quiv[lab] = _quiver(b.field if b.field is not b.base_field else b.base_field,
                                c, [tr.position for tr in traces if tr.run == lab])
            if "field_regions" in scn.outputs.figures and b.field is not b.base_field:
                regions[lab] = _regions(b.field, quiv[lab])
    primary = next((b for b in built if b.config.role == "follower"), built[0])
    jc = primary.built_curve.joint_curve
    circle = (np.asarray(jc.center), float(jc.radius), np.asarray(jc.tool_axis)) \
        if jc is not None else None
    av = primary.config.field.avoidance
    return Geometry(
        dim=primary.curve.dim, curves=curves_, curve_at=curve_at, time_varying=tv,
        obstacles=obst, gates=[g.model_dump(mode="json") for g in scn.gates], singular=sing,
        quiver=quiv, tube=primary.bound if scn.outputs.tube else None, circle=circle,
        avoidance=av.model_dump(mode="json") if av is not None else None,
        v_m=primary.v_m, speed=primary.config.field.speed, snapshots=_snapshot_times(scn),
        regions=regions)


def sample_curve(curve: Any, t: float, m: int = CURVE_SAMPLES) -> np.ndarray:
    """``m`` points of a curve at time ``t``, equally spaced in its parameter.

    Parameters
    ----------
    curve : vfnav.curves.Curve
        The curve.
    t : float
        Time, s.
    m : int
        Number of points.

    Returns
    -------
    numpy.ndarray, shape (m, n)
        The points.
    """
    s0, s1 = curve.interval
    s = np.linspace(s0, s1, m)
    return curve.point(s, t)


def _bbox(points: list[np.ndarray], margin: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    pts = np.vstack([p[np.all(np.isfinite(p), axis=-1)] for p in points if len(p)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    size = float(np.max(hi - lo))
    return lo - margin * size, hi + margin * size


def _quiver(fld: Any, curve: Any, paths: list[np.ndarray]) -> tuple[np.ndarray, ...]:
    lo, hi = _bbox([sample_curve(curve, 0.0, 400)] + [p[:, :2] for p in paths], 0.12)
    xs = np.linspace(lo[0], hi[0], QUIVER_SIDE)
    ys = np.linspace(lo[1], hi[1], QUIVER_SIDE)
    X, Y = np.meshgrid(xs, ys)
    P = np.stack([X, Y], axis=-1)
    try:
        V = fld.velocity(P.reshape(-1, 2), 0.0).reshape(P.shape)
    except Exception:  # noqa: BLE001 - a field that cannot batch (e.g. inside an obstacle)
        V = np.array([[_safe_velocity(fld, p) for p in row] for row in P])
    n = np.linalg.norm(V, axis=-1, keepdims=True)
    V = V / np.where(n > 0, n, 1.0)
    return X, Y, V[..., 0], V[..., 1]


def _regions(fld: Any, quiver: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """The case of (3.72) that the navigation field ``fld`` takes over the quiver's box."""
    X0, Y0 = quiver[0], quiver[1]
    xs = np.linspace(X0.min(), X0.max(), REGIONS_SIDE)
    ys = np.linspace(Y0.min(), Y0.max(), REGIONS_SIDE)
    X, Y = np.meshgrid(xs, ys)
    P = np.stack([X, Y], axis=-1).reshape(-1, 2)
    mode = np.asarray(fld.evaluate(P, 0.0).mode).reshape(X.shape)
    return X, Y, mode


def _safe_velocity(fld: Any, p: np.ndarray) -> np.ndarray:
    try:
        return np.asarray(fld.velocity(p, 0.0), dtype=np.float64)
    except Exception:  # noqa: BLE001
        return np.zeros(2)


def field_data(scn: S.Scenario, run: str | None = None, side: int = 25) -> dict[str, Any]:
    """Samples of the field of a scenario's curve, for ``vfnav field``.

    Parameters
    ----------
    scn : Scenario
        The scenario.
    run : str, optional
        Label of the run whose curve and field to use (default: the first).
    side : int
        Arrows per side in 2D (3D uses about ``side / 3`` per side).

    Returns
    -------
    dict
        ``dim``, ``curve`` (M, n), ``name``, and in 2D ``X, Y, U, V`` (the unit field on a grid)
        and ``singular`` (k, 2); in 3D ``P`` (k, 3) and ``V`` (k, 3).
    """
    from ..field import VectorField

    runs = expand_runs(scn)
    rc = next((r for r in runs if r.label == run), None) if run else runs[0]
    if rc is None:
        raise ScenarioError([("", f"unknown run {run!r}; runs: "
                                  f"{', '.join(r.label for r in runs)}")])
    curve = R.build_curve(rc.curve).curve
    pts = sample_curve(curve, 0.0)
    sing = None
    if curve.dim == 2:
        sing = singular_set(curve, rc.field.speed)
    fld, _ = R.build_field(rc.field, curve, None,
                           sing if rc.field.gain.type == "singular_aware" else None)
    title = f"{scn.title}\nv_r = {rc.field.speed:g}, G = {fld.gain.name}"
    if rc.field.closest == "local":
        title += "; global closest point (the robot searches locally, (5.1))"
    out: dict[str, Any] = {"dim": curve.dim, "curve": pts, "name": scn.name, "title": title}
    if curve.dim == 2:
        lo, hi = _bbox([pts], 0.25)
        xs = np.linspace(lo[0], hi[0], side)
        ys = np.linspace(lo[1], hi[1], side)
        X, Y = np.meshgrid(xs, ys)
        P = np.stack([X, Y], axis=-1).reshape(-1, 2)
        V = fld.velocity(P, 0.0).reshape(X.shape + (2,))
        out.update(X=X, Y=Y, U=V[..., 0], V=V[..., 1], singular=sing)
    else:
        if curve.dim > 3:
            raise ScenarioError([("curve", f"the field can be drawn in 2D and 3D, this curve "
                                           f"lives in {curve.dim}D")])
        lo, hi = _bbox([pts], 0.2)
        k = max(4, side // 3)
        grids = np.meshgrid(*[np.linspace(lo[i], hi[i], k) for i in range(3)], indexing="ij")
        P = np.stack(grids, axis=-1).reshape(-1, 3)
        V = VectorField(curve, speed=rc.field.speed, gain=fld.gain, strict=False).velocity(P)
        out.update(P=P, V=V)
    return out
