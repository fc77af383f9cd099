"""Reading scenario files: YAML (safe loader) -> :class:`Scenario`, then the checks no schema
can make alone (dimensions that must agree, v_m < v_r, k_beta > Delta_omega, ...).

Nothing read from a file is ever executed: the YAML safe loader builds plain data, pydantic
checks it, and the registry maps ``type:`` names to constructors.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from . import schema as S
from .errors import ScenarioError, from_pydantic

__all__ = ["load", "loads", "parse", "validate", "names", "catalogue_text", "RunConfig",
           "expand_runs", "resolve_source"]

#: Folder of the built-in catalogue inside the package.
_CATALOGUE = "catalogue"


class _UniqueKeyLoader(yaml.SafeLoader):
    """The YAML safe loader, refusing a key written twice in one mapping."""


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False
                       ) -> dict[Any, Any]:
    seen: dict[Any, Any] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"key {key!r} is written twice", key_node.start_mark)
        seen[key] = True
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _construct_mapping)
# YAML 1.2 floats: an exponent without a dot (``5e-1``, ``1e300``) is a number, as in YAML 1.2
# and JSON, not the string that YAML 1.1 makes of it.
_UniqueKeyLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))

#: Deepest nesting of mappings and lists a scenario file may have (the schema needs 5).
MAX_DEPTH = 32


def _check_plain(data: Any, source: str | None) -> None:
    """Refuse data that no scenario has: nesting deeper than :data:`MAX_DEPTH`, integers
    beyond the range of a float (walked without recursion, so any depth is safe)."""
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        node, path, depth = stack.pop()
        if isinstance(node, dict | list):
            if depth >= MAX_DEPTH:
                raise ScenarioError([(path, f"is nested more than {MAX_DEPTH} levels deep")],
                                    source)
            items = node.items() if isinstance(node, dict) else enumerate(node)
            for k, v in items:
                sub = f"{path}[{k}]" if isinstance(node, list) else (
                    f"{path}.{k}" if path else str(k))
                stack.append((v, sub, depth + 1))
        elif isinstance(node, int) and not isinstance(node, bool) and abs(node) > 1e308:
            raise ScenarioError([(path, f"is a number too large for a float "
                                        f"({len(str(abs(node)))} digits)")], source)


# -------------------------------------------------------------------------- catalogue
def names() -> list[str]:
    """Names of the built-in scenarios, sorted.

    Returns
    -------
    list of str
        E.g. ``["diffdrive-ellipse", ..., "quad-knot", ...]``.
    """
    root = resources.files(__package__).joinpath(_CATALOGUE)
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml"))


def catalogue_text(name: str) -> str:
    """The YAML text of a built-in scenario (to copy and edit).

    Parameters
    ----------
    name : str
        A name from :func:`names`.

    Returns
    -------
    str
        The file's text, comments included.

    Raises
    ------
    ScenarioError
        For an unknown name.
    """
    if name not in names():
        raise ScenarioError([("", f"unknown scenario {name!r}; built-in scenarios: "
                                  f"{', '.join(names())}")])
    return resources.files(__package__).joinpath(_CATALOGUE, f"{name}.yaml").read_text("utf-8")


def resolve_source(source: str | Path) -> tuple[str, str]:
    """The text and a display name of a scenario given by name or by file path.

    Parameters
    ----------
    source : str or Path
        A built-in name or a path to a YAML file.

    Returns
    -------
    text : str
        The YAML text.
    label : str
        The name or the path, for messages.
    """
    src = str(source)
    if src in names():
        return catalogue_text(src), src
    path = Path(src)
    if path.is_file():
        try:
            return path.read_text("utf-8"), src
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError([("", f"cannot read {src}: {exc}")]) from exc
    if path.suffix in (".yaml", ".yml") or "/" in src:
        raise ScenarioError([("", f"no such file: {src}")])
    raise ScenarioError([("", f"unknown scenario {src!r} (not a built-in name nor a file); "
                              f"built-in scenarios: {', '.join(names())}")])


# ---------------------------------------------------------------------------- parsing
def loads(text: str, source: str | None = None) -> S.Scenario:
    """Parse and check scenario YAML text.

    Parameters
    ----------
    text : str
        YAML text.
    source : str, optional
        Name for the messages.

    Returns
    -------
    Scenario
        The checked scenario.

    Raises
    ------
    ScenarioError
        With one message per problem, each with its key path.
    """
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a safe loader subclass
    except RecursionError:
        raise ScenarioError([("", f"not a scenario: nested more than {MAX_DEPTH} levels "
                                  "deep")], source) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        what = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError([("", f"not valid YAML{where}: {what}")], source) from None
    return parse(data, source)


def load(source: str | Path) -> S.Scenario:
    """Load a scenario by built-in name or file path.

    Parameters
    ----------
    source : str or Path
        A name from :func:`names` or a path to a YAML file.

    Returns
    -------
    Scenario
        The checked scenario.
    """
    text, label = resolve_source(source)
    return loads(text, label)


def parse(data: Any, source: str | None = None) -> S.Scenario:
    """Check plain data (as read from YAML) and build the :class:`Scenario`.

    Parameters
    ----------
    data : Any
        A mapping.
    source : str, optional
        Name for the messages.

    Returns
    -------
    Scenario
        The checked scenario.
    """
    import pydantic

    _check_plain(data, source)
    if not isinstance(data, dict):
        kind = "empty" if data is None else type(data).__name__
        raise ScenarioError([("", f"must be a mapping of sections (name, curve, robot, ...), "
                                  f"got {kind}")], source)
    try:
        scn = S.Scenario.model_validate(data)
    except pydantic.ValidationError as exc:
        raise from_pydantic(exc, S.Scenario, data, source) from None
    problems = validate(scn)
    if problems:
        raise ScenarioError(problems, source)
    return scn


# ------------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class RunConfig:
    """One run of a scenario with every section resolved (the base or the case's own).

    Attributes
    ----------
    label, title, role : str
        The case (``main`` when the scenario has no ``runs:``).
    group : str or None
        Cases with the same group are drawn side by side in the comparison figure.
    index : int or None
        Position in ``runs:`` (None for ``main``).
    curve, field, robot, controller, disturbances, failures, saturation, initial, obstacles
        Sections.
    paths : dict of str to str
        Key path of each section in the file (``runs[1].controller`` when the case replaced it).
    """

    label: str
    title: str
    role: str
    group: str | None
    index: int | None
    curve: Any
    field: S.FieldSpec
    robot: Any
    controller: Any
    disturbances: tuple[Any, ...]
    failures: tuple[tuple[float, float], ...]
    saturation: float | None
    initial: S.InitialSpec
    obstacles: tuple[Any, ...]
    paths: dict[str, str]


def expand_runs(scn: S.Scenario) -> list[RunConfig]:
    """The runs of a scenario: its ``runs:`` cases, or one run ``main``.

    Parameters
    ----------
    scn : Scenario
        The scenario.

    Returns
    -------
    list of RunConfig
        One per case.
    """
    cases: list[tuple[int | None, Any]] = list(enumerate(scn.runs)) or [(None, None)]
    out = []
    for i, case in cases:
        sec: dict[str, Any] = {}
        paths: dict[str, str] = {}
        for name in S.SECTION_OVERRIDES:
            own = getattr(case, name) if case is not None else None
            sec[name] = own if own is not None else getattr(scn, name)
            paths[name] = f"runs[{i}].{name}" if own is not None else name
        out.append(RunConfig(
            label=case.label if case is not None else "main",
            title=(case.title or case.label) if case is not None else scn.title,
            role=case.role if case is not None else "follower",
            group=case.group if case is not None else None,
            index=i, curve=sec["curve"],
            field=sec["field"], robot=sec["robot"], controller=sec["controller"],
            disturbances=tuple(sec["disturbances"]),
            failures=tuple((float(a), float(b)) for a, b in sec["failures"]),
            saturation=sec["saturation"], initial=sec["initial"],
            obstacles=tuple(sec["obstacles"]), paths=paths))
    return out


#: What to install when a scenario flies RotorPy's vehicles without RotorPy.
ROTORPY_EXTRA = 'pip install "vfnav[rotorpy]"'


def _rotorpy_problems(rc: RunConfig, scn: S.Scenario) -> list[tuple[str, str]]:
    """What a run on a RotorPy vehicle cannot have, and whether RotorPy is there to fly it."""
    import importlib.util

    rp = rc.paths
    probs: list[tuple[str, str]] = []
    if importlib.util.find_spec("rotorpy") is None:
        probs.append((f"{rp['robot']}.type", f"flies RotorPy's vehicles, and RotorPy is not "
                                             f"installed: {ROTORPY_EXTRA} (rotorpy==3.0.0)"))
    c = rc.controller
    want = {"quadcopter": "ctbr", "se3": "motor_speeds"}.get(c.type)
    if want is not None and rc.robot.input != want:
        probs.append((f"{rp['robot']}.input", f"controller {c.type!r} commands {want!r}; "
                                              f"got {rc.robot.input!r}"))
    if c.type == "quadcopter" and c.thrust_max is not None:
        probs.append((f"{rp['controller']}.thrust_max", "is the vehicle's own largest thrust "
                                                        "on RotorPy; remove it"))
    if rc.disturbances:
        probs.append((rp["disturbances"], "RotorPy scenarios take their disturbance from "
                                          "`robot.wind` (which the controller never reads)"))
    if scn.bound is not None and rc.role == "follower":
        probs.append(("bound", "the bounds of the thesis assume its model, not RotorPy's "
                               "vehicles; remove `bound:`"))
    return probs


# ------------------------------------------------------------------ semantic checks
def _curve_problems(c: Any, cp: str = "curve") -> tuple[list[tuple[str, str]], Any]:
    """Problems of a ``curve:`` section and the built curve (None when it cannot be built)."""
    from .. import curves
    from .registry import build_curve

    probs: list[tuple[str, str]] = []
    if c.type == "named":
        if c.name not in curves.names():
            return [(f"{cp}.name", f"unknown curve {c.name!r}; expected one of "
                                   f"{', '.join(curves.names())}")], None
    if c.type in ("points", "waypoints"):
        pts = c.points if c.type == "points" else c.waypoints
        key = "points" if c.type == "points" else "waypoints"
        n = len(pts[0])
        if n < 2:
            probs.append((f"{cp}.{key}[0]", f"must have at least 2 coordinates, got {n}"))
        for i, p in enumerate(pts):
            if len(p) != n:
                probs.append((f"{cp}.{key}[{i}]",
                              f"must have {n} coordinates like {key}[0], got {len(p)}"))
                break
        if probs:
            return probs, None
    try:
        built = build_curve(c)
    except curves.FormulaError as exc:
        # the grammar's message: the reason, the column, and a caret under the formula
        return [(f"{cp}.{exc.label}", str(exc).split(": ", 1)[1])], None
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        path = cp
        if c.type == "named":
            for key in c.params:
                if f"`{key}`" in msg or f"'{key}'" in msg:
                    path = f"{cp}.params.{key}"
                    break
            else:
                path = f"{cp}.params"
        return [(path, f"cannot build the curve: {msg}")], None
    return [], built


def _motion_problems(ob: Any, base: str) -> list[tuple[str, str]]:
    """Problems of an obstacle's ``motion`` (formulas refused, shapes that do not fit)."""
    from .. import curves
    from .registry import build_obstacle

    try:
        build_obstacle(ob)
    except curves.FormulaError as exc:
        return [(f"{base}.motion.{exc.label}", str(exc).split(": ", 1)[1])]
    except (TypeError, ValueError) as exc:
        return [(f"{base}.motion", str(exc))]
    return []


def _dims_problems(rc: RunConfig, dim: int) -> list[tuple[str, str]]:
    from .registry import CONTROLLERS_FOR, ROBOT_INPUTS, robot_dim

    probs: list[tuple[str, str]] = []
    rp = rc.paths
    rdim = robot_dim(rc.robot)
    if rdim != dim:
        probs.append((f"{rp['robot']}.type", f"robot {rc.robot.type!r} moves in {rdim}D but the "
                                             f"curve is in {dim}D"))
    allowed = CONTROLLERS_FOR[rc.robot.type]
    if rc.controller.type not in allowed:
        probs.append((f"{rp['controller']}.type",
                      f"controller {rc.controller.type!r} does not drive robot "
                      f"{rc.robot.type!r}; use one of: {', '.join(allowed)}"))
    ini = rc.initial
    ip = rp["initial"]
    if (ini.position is None) == (ini.positions is None):
        probs.append((ip, "give exactly one of `position` (one start) or `positions` "
                          "(one run from each)"))
    else:
        starts = [ini.position] if ini.position is not None else ini.positions
        key = "position" if ini.position is not None else "positions"
        want = 2 if rc.robot.type in ("unicycle", "skid_steer") else rdim
        for i, p in enumerate(starts):
            where = f"{ip}.{key}" + (f"[{i}]" if key == "positions" else "")
            if len(p) != want:
                probs.append((where, f"must have {want} coordinates (robot {rc.robot.type!r}), "
                                     f"got {len(p)}"))
    if ini.velocity is not None:
        if rc.robot.type not in ("quadcopter", "double_integrator", "rotorpy"):
            probs.append((f"{ip}.velocity", f"robot {rc.robot.type!r} has no velocity state"))
        elif len(ini.velocity) != rdim:
            probs.append((f"{ip}.velocity", f"must have {rdim} components, got "
                                            f"{len(ini.velocity)}"))
    inputs = ROBOT_INPUTS(rc.robot)
    for i, d in enumerate(rc.disturbances if rc.robot.type != "rotorpy" else ()):
        base = f"{rp['disturbances']}[{i}]"
        if d.input not in inputs:
            probs.append((f"{base}.input", f"robot {rc.robot.type!r} has inputs "
                                           f"{', '.join(inputs)}; got {d.input!r}"))
            continue
        target = inputs[d.input]
        n = 3 if target == "force" else len(target)
        vec = getattr(d, "vector", None) if d.type == "constant" else getattr(d, "amplitude",
                                                                             None)
        if vec is not None and len(vec) != n:
            key = "vector" if d.type == "constant" else "amplitude"
            probs.append((f"{base}.{key}", f"must have {n} components for input {d.input!r}, "
                                           f"got {len(vec)}"))
        if d.type == "away_from_curve" and target != "force" and len(target) != dim:
            probs.append((f"{base}.input", f"`away_from_curve` pushes in the curve's space; "
                                           f"input {d.input!r} is not a position-space input"))
    for i, ob in enumerate(rc.obstacles):
        base = f"{rp['obstacles']}[{i}]"
        if ob.motion is not None:
            probs += _motion_problems(ob, base)
        if ob.type == "polygon":
            if dim != 2:
                probs.append((f"{base}.type", "a polygon obstacle needs a planar (2D) curve"))
            for j, v in enumerate(ob.vertices):
                if len(v) != 2:
                    probs.append((f"{base}.vertices[{j}]", f"must have 2 coordinates, got "
                                                           f"{len(v)}"))
                    break
        else:
            if len(ob.center) != dim:
                probs.append((f"{base}.center", f"must have {dim} coordinates like the curve, "
                                                f"got {len(ob.center)}"))
            if ob.type == "box":
                if len(ob.half_extents) != dim:
                    probs.append((f"{base}.half_extents", f"must have {dim} components, got "
                                                          f"{len(ob.half_extents)}"))
                elif min(ob.half_extents) <= 0:
                    probs.append((f"{base}.half_extents", f"must be > 0, got "
                                                          f"{ob.half_extents}"))
    for key, ivs in (("failures", rc.failures),):
        for i, (a, b) in enumerate(ivs):
            if not a < b:
                probs.append((f"{rp[key]}[{i}]", f"must be [start, end] with start < end, got "
                                                 f"[{a:g}, {b:g}]"))
    if rc.robot.type == "skid_steer":
        for i, (a, b) in enumerate(rc.robot.slip):
            if not a < b:
                probs.append((f"{rp['robot']}.slip[{i}]", f"must be [start, end] with start < "
                                                          f"end, got [{a:g}, {b:g}]"))
    av = rc.field.avoidance
    if av is not None:
        fp = f"{rp['field']}.avoidance"
        if not av.lam < av.D_in:
            probs.append((f"{fp}.D_in", f"must be > lam = {av.lam:g}, got {av.D_in:g}"))
        if not av.D_in <= av.D_in0:
            probs.append((f"{fp}.D_in0", f"must be >= D_in = {av.D_in:g}, got {av.D_in0:g}"))
    if rc.field.closest == "local" and rc.field.window is not None and rc.controller.type in (
            "trajectory_tracker",):
        probs.append((f"{rp['field']}.closest", "the trajectory tracker uses no field"))
    return probs


def _delta_omega(rc: RunConfig, scn: S.Scenario) -> tuple[float, str] | None:
    """Largest body-rate disturbance bound of a run and where it comes from."""
    best: tuple[float, str] | None = None
    for i, d in enumerate(rc.disturbances):
        if d.input != "body_rates":
            continue
        if d.type in ("random_bounded", "away_from_curve"):
            val = d.bound
        elif d.type == "constant":
            val = math.sqrt(sum(v * v for v in d.vector))
        else:
            val = math.sqrt(sum(v * v for v in d.amplitude))
        where = f"{rc.paths['disturbances']}[{i}]"
        if best is None or val > best[0]:
            best = (val, where)
    if scn.bound is not None and scn.bound.type == "quadcopter":
        if best is None or scn.bound.delta_omega > best[0]:
            best = (scn.bound.delta_omega, "bound.delta_omega")
    return best


def _physics_problems(rc: RunConfig, scn: S.Scenario, curve: Any) -> list[tuple[str, str]]:
    from ..field import VectorField

    probs: list[tuple[str, str]] = []
    fp = rc.paths["field"]
    if rc.controller.type == "quadcopter":
        dw = _delta_omega(rc, scn)
        if dw is not None and not rc.controller.k_beta > dw[0]:
            probs.append((f"{rc.paths['controller']}.k_beta",
                          f"must be > Delta_omega = {dw[0]:g} rad/s (the body-rate disturbance "
                          f"bound of {dw[1]}; Lemma 14), got {rc.controller.k_beta:g}"))
    if curve is not None and curve.time_varying and rc.controller.type != "trajectory_tracker":
        try:
            v_m = VectorField(curve, speed=rc.field.speed, strict=False).max_local_speed(
                0.0, scn.time.duration)
        except (TypeError, ValueError) as exc:
            return probs + [(fp, f"cannot evaluate the curve's speed: {exc}")]
        if not v_m < rc.field.speed:
            probs.append((f"{fp}.speed",
                          f"must be > v_m = {v_m:.4g} m/s, the largest normal speed of the "
                          f"curve over the run's {scn.time.duration:g} s (Assumption 3), got "
                          f"{rc.field.speed:g}"))
    if rc.field.gain.type == "singular_aware" and curve is not None and curve.dim != 2:
        probs.append((f"{fp}.gain.type", "the gain (3.45) needs the singular set, sampled only "
                                         "for planar curves"))
    return probs


def _check_problems(scn: S.Scenario, runs: list[RunConfig]) -> list[tuple[str, str]]:
    from .metrics import METRICS

    probs: list[tuple[str, str]] = []
    labels = [r.label for r in runs]
    if len(set(labels)) != len(labels):
        probs.append(("runs", f"labels must be unique, got {labels}"))
    for i, ck in enumerate(scn.checks):
        base = f"checks[{i}]"
        if ck.metric not in METRICS:
            probs.append((f"{base}.metric", f"unknown metric {ck.metric!r}; expected one of "
                                            f"{', '.join(sorted(METRICS))}"))
        given = [k for k in ("max", "min", "equals") if getattr(ck, k) is not None]
        if len(given) != 1:
            probs.append((base, f"give exactly one of max, min or equals, got "
                                f"{', '.join(given) or 'none'}"))
        if ck.run is not None and ck.run not in labels:
            probs.append((f"{base}.run", f"unknown run {ck.run!r}; runs: {', '.join(labels)}"))
        for key in ("max", "min"):
            lim = getattr(ck, key)
            if isinstance(lim, str):
                run, _, metric = lim.rpartition("/")
                if metric not in METRICS:
                    probs.append((f"{base}.{key}", f"unknown metric {metric!r} in limit "
                                                   f"{lim!r}"))
                if run and run not in labels:
                    probs.append((f"{base}.{key}", f"unknown run {run!r} in limit {lim!r}"))
    if scn.convergence.distance == "bound" and scn.bound is None:
        probs.append(("convergence.distance", "is `bound` but the scenario has no `bound:`"))
    if scn.bound is not None and scn.bound.type == "quadcopter":
        if any(r.controller.type != "quadcopter" for r in runs if r.role == "follower"):
            probs.append(("bound.type", "the bound of Proposition 5 needs the quadcopter "
                                        "controller"))
    if scn.sensing is not None and any(len(r.obstacles) and r.robot.type not in (
            "unicycle", "skid_steer") for r in runs):
        probs.append(("sensing", "the range scanner is for ground robots (a pose x, y, yaw)"))
    for rc in runs:
        if rc.field.stop_at_end is not None and rc.controller.type not in ("velocity",
                                                                            "acceleration"):
            probs.append((f"{rc.paths['field']}.stop_at_end", "is for the velocity and "
                          f"acceleration controllers, not {rc.controller.type!r}"))
    if scn.measurement is not None:
        dt = 1.0 / (scn.time.control_rate * scn.time.substeps)
        r = 1.0 / (scn.measurement.rate * dt)
        if round(r) < 1 or abs(r - round(r)) > 1e-9 * round(r):   # simulate's step tolerance
            probs.append(("measurement.rate", f"{scn.measurement.rate:g} Hz: its period must be "
                          f"a whole number of integration steps (dt = 1/(control_rate "
                          f"substeps) = {dt:.6g} s)"))
        if scn.measurement.velocity == "estimated" and any(
                r.robot.type not in ("quadcopter", "double_integrator")
                or getattr(r.robot, "dim", 3) > 3 for r in runs):
            probs.append(("measurement.velocity", "`estimated` needs a robot with a velocity "
                          "in its state of at most 3 dimensions (quadcopter, "
                          "double_integrator)"))
    for i, fig in enumerate(scn.outputs.figures):
        if fig not in S.FIGURE_KINDS:
            probs.append((f"outputs.figures[{i}]", f"unknown figure {fig!r}; expected one of "
                                                   f"{', '.join(S.FIGURE_KINDS)}"))
    if scn.outputs.animate_runs is not None:
        for i, lab in enumerate(scn.outputs.animate_runs):
            if lab not in labels:
                probs.append((f"outputs.animate_runs[{i}]", f"unknown run {lab!r}"))
    return probs


def validate(scn: S.Scenario) -> list[tuple[str, str]]:
    """Every problem the schema alone cannot see.

    Parameters
    ----------
    scn : Scenario
        A parsed scenario.

    Returns
    -------
    list of (str, str)
        ``(key path, message)`` pairs; empty when the scenario can run.
    """
    runs = expand_runs(scn)
    probs: list[tuple[str, str]] = []
    built_by_path: dict[str, Any] = {}
    dims = set()
    for rc in runs:
        cp = rc.paths["curve"]
        if cp not in built_by_path:
            cprobs, built = _curve_problems(rc.curve, cp)
            probs += cprobs
            built_by_path[cp] = built
        built = built_by_path[cp]
        dim = built.curve.dim if built is not None else None
        if dim is not None:
            dims.add(dim)
            probs += _dims_problems(rc, dim)
        probs += _physics_problems(rc, scn, built.curve if built is not None else None)
        aux = rc.field.avoidance.auxiliary if rc.field.avoidance is not None else "field"
        if not isinstance(aux, str) and dim is not None and len(aux) != dim:
            probs.append((f"{rc.paths['field']}.avoidance.auxiliary", f"must have {dim} "
                          f"coordinates (the curve's dimension), got {len(aux)}"))
        if rc.field.stop_at_end is not None and built is not None and built.curve.closed:
            probs.append((f"{rc.paths['field']}.stop_at_end", "needs an open curve "
                          "(`closed: false`): a closed curve has no end"))
    for rc in runs:
        if rc.robot.type == "rotorpy":
            probs += _rotorpy_problems(rc, scn)
    probs += _check_problems(scn, runs)
    if scn.gates and dims and dims != {3}:
        probs.append(("gates", "gates are for 3D curves"))
    # one message per path and text
    out: list[tuple[str, str]] = []
    for p in probs:
        if p not in out:
            out.append(p)
    return out
