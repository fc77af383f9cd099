"""Campaigns: one scenario run many times over parameter grids, random draws and seeds.

The thesis' results are bounds that hold for every bounded disturbance (Proposition 3 and
(3.38), (5.4); Proposition 5 and (4.29)). A campaign runs a scenario over a grid of parameter
values (``set``), random draws (``draw``) and seeds, each run through the one road
:func:`vfnav.scenarios.simulate_scenario`, and tabulates every run's metrics: how often a
bound holds, where it breaks, which gains do best.

Key paths address the scenario's YAML mapping: dotted keys with ``[i]`` list indices
(``field.gain.k_f``, ``disturbances[0].bound``, ``initial.position``). Each run's mapping is
checked by :func:`vfnav.scenarios.parse`, so a bad key or value is refused with the usual
``key.path: message`` before any run starts.

Values of a ``set`` key: ``lo:hi:n`` (``n`` values from ``lo`` to ``hi``, ``numpy.linspace``),
``a,b,c`` (a list; each item read as a YAML scalar), or one YAML flow value
(``[1.0, 2.0, 3.0]``, ``{type: constant, input: force, vector: [0, 0, 1]}``). The grid is the
product of every ``set`` key's values.

Draws of a ``draw`` key, one per run from the run's seed: ``box(lo,hi)`` (alias
``uniform``: uniform in ``[lo, hi)`` per coordinate of the key's current value, a number or a
list of numbers), ``normal(mu,sigma)`` (per coordinate), ``choice(a,b,...)`` (one of the
values), ``randint(lo,hi)`` (an integer in ``[lo, hi]``).

Disturbance shapes (``shapes``), one per item of ``disturbances:`` per run, each within the
item's bound (its ``bound``, or the norm of its ``vector`` / ``amplitude``), keeping its input
and start time:

- ``random``: ``random_bounded`` uniform in the ball, the item's hold time;
- ``sphere``: ``random_bounded`` on the sphere ``|d| = bound`` (always at the bound);
- ``away``: ``away_from_curve``, norm ``bound`` along ``grad D`` (the worst case of (3.38));
- ``constant``: a constant vector of norm ``bound`` in a random direction;
- ``sinusoid``: ``bound u sin(2 pi f t + phase)``, ``u`` a random unit vector, ``f``
  log-uniform in [0.05, 2] Hz, ``phase`` uniform.

Seeds. Run ``j`` of ``seeds`` (``seed``, ``seed + 1``, ...) draws everything random from
``numpy.random.default_rng(seed_j)`` in a fixed order: the ``draw`` keys in the order given,
then the shapes, then a new ``seed`` for every ``random_bounded`` disturbance that no ``set``
or ``draw`` names. The same seed gives the same draws at every grid point (common random
numbers: gains are compared under the same disturbances). Every run is a plain scenario:
its full YAML (``runs/<run_id>.yaml``) and its ``vfnav run --set ...`` line (the ``replay``
column) replay it alone.

The campaign folder::

    sweep.json            what was asked (base scenario, keys, draws, seeds), the columns
    parts/<run_id>.parquet  one row per finished run, written atomically as the run ends
    runs/<run_id>.yaml    the scenario of each run, as run
    results.parquet       every row, in run order (rewritten when the campaign ends)
    summary.md            the summary table; figures as PNG beside it

A run's identity ``run_id`` is a hash of the base scenario, the duration, its overrides and its
seed: a campaign started again with the same options skips the runs whose part file exists
(except runs that ended with an internal ``error``, which are tried again).
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import re
import socket
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .errors import ScenarioError
from .loader import _UniqueKeyLoader, parse, resolve_source

__all__ = ["SweepSpec", "SweepTask", "SweepResult", "Draw", "parse_key", "parse_values",
           "parse_draw", "apply_overrides", "parse_single", "load_mapping", "replay_command",
           "plan", "execute_run", "run_sweep", "read_results", "SHAPES", "ENGINES",
           "RESULT_COLUMNS"]

#: Disturbance shapes a campaign can draw (see the module notes).
SHAPES = ("random", "sphere", "away", "constant", "sinusoid")
#: Engines: a local process pool, or a Ray cluster (extra ``ray``).
ENGINES = ("local", "ray")
#: Frequency range of the ``sinusoid`` shape, Hz (log-uniform): slow drifts to fast gusts.
SINUSOID_FREQUENCIES = (0.05, 2.0)
#: Most runs one campaign may have (the grid times the seeds).
MAX_RUNS = 1_000_000
#: Most values one ``lo:hi:n`` range may give.
MAX_RANGE = 10_000

_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_KEY_RE = re.compile(rf"^{_NAME}(?:\.{_NAME}|\[\d+\])*$")
_PART_RE = re.compile(rf"({_NAME})|\[(\d+)\]")
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_RANGE_RE = re.compile(rf"^({_NUM}):({_NUM}):(\d+)$")
_DRAW_RE = re.compile(r"^([a-z_]+)\((.*)\)$")
_DRAWS = {"box": 2, "uniform": 2, "normal": 2, "randint": 2, "choice": -1}


# ------------------------------------------------------------------------- key paths
def parse_key(key: str, option: str = "--set") -> tuple[str | int, ...]:
    """Split a key path into its parts: ``"runs[1].field.speed"`` -> ``("runs", 1, ...)``.

    Parameters
    ----------
    key : str
        Dotted key path with ``[i]`` list indices.
    option : str
        The option or section that gave it, for the message.

    Returns
    -------
    tuple of str and int
        Mapping keys (str) and list indices (int).

    Raises
    ------
    ScenarioError
        For text that is not a key path.
    """
    if not isinstance(key, str) or not _KEY_RE.match(key):
        raise ScenarioError([(option, f"expected a key path like field.gain.k_f or "
                                      f"disturbances[0].bound, got {key!r}")])
    return tuple(m.group(1) if m.group(1) is not None else int(m.group(2))
                 for m in _PART_RE.finditer(key))


def _yaml_value(text: str, where: str) -> Any:
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a safe loader subclass
    except yaml.YAMLError as exc:
        raise ScenarioError([(where, f"cannot read the value {text!r}: "
                                     f"{getattr(exc, 'problem', exc)}")]) from None


def parse_values(key: str, text: Any, option: str = "--set") -> list[Any]:
    """The values of a ``set`` key: ``lo:hi:n``, ``a,b,c`` or one YAML flow value.

    Parameters
    ----------
    key : str
        The key path (for the messages).
    text : str, number, bool or list
        ``"1:5:9"`` (9 values from 1 to 5), ``"0.5,1,2"``, ``"[1.0, 2.0]"`` (one value); a
        list (from a ``sweep:`` section) is the values themselves, a number one value.
    option : str
        The option or section that gave it, for the message.

    Returns
    -------
    list
        The values, in order.
    """
    where = f"{option} {key}"
    if isinstance(text, list):
        if not text:
            raise ScenarioError([(where, "expected at least one value, got []")])
        return list(text)
    if not isinstance(text, str):
        return [text]
    s = text.strip()
    if not s:
        raise ScenarioError([(where, "expected a value, lo:hi:n or a,b,c; got nothing")])
    if s[0] in "[{":
        return [_yaml_value(s, where)]
    m = _RANGE_RE.match(s)
    if m:
        lo, hi, n = float(m.group(1)), float(m.group(2)), int(m.group(3))
        if not 1 <= n <= MAX_RANGE:
            raise ScenarioError([(where, f"lo:hi:n needs 1 <= n <= {MAX_RANGE}, got n = {n}")])
        return [float(v) for v in np.linspace(lo, hi, n)]
    if ":" in s and "," not in s and re.match(rf"^{_NUM}:", s):
        raise ScenarioError([(where, f"expected lo:hi:n (two numbers and a count), got {s!r}")])
    return [_yaml_value(item.strip(), where) for item in s.split(",")]


def parse_single(key: str, text: str, option: str = "--set") -> Any:
    """One value of ``vfnav run --set KEY=VALUE``: the text read as one YAML value.

    Parameters
    ----------
    key : str
        The key path (checked here).
    text : str
        YAML text: ``3``, ``true``, ``[1.0, 2.0]``, ``{type: constant, ...}``.
    option : str
        The option, for the message.

    Returns
    -------
    Any
        The value.
    """
    parse_key(key, option)
    if not text.strip():
        raise ScenarioError([(f"{option} {key}", "expected a value after =")])
    return _yaml_value(text, f"{option} {key}")


@dataclass(frozen=True)
class Draw:
    """One random draw of a campaign.

    Parameters
    ----------
    key : str
        The key path drawn.
    kind : str
        ``box`` (uniform per coordinate), ``normal``, ``choice`` or ``randint``.
    args : tuple
        ``(lo, hi)``, ``(mu, sigma)`` or the choices.
    """

    key: str
    kind: str
    args: tuple[Any, ...]


def parse_draw(key: str, text: str, option: str = "--draw") -> Draw:
    """Read a draw: ``box(lo,hi)``, ``uniform(lo,hi)``, ``normal(mu,sigma)``,
    ``choice(a,b,...)`` or ``randint(lo,hi)``.

    Parameters
    ----------
    key : str
        The key path.
    text : str
        The distribution.
    option : str
        The option or section that gave it, for the message.

    Returns
    -------
    Draw
        The checked draw.
    """
    where = f"{option} {key}"
    parse_key(key, option)
    m = _DRAW_RE.match(str(text).strip())
    if not m or m.group(1) not in _DRAWS:
        raise ScenarioError([(where, f"expected box(lo,hi), uniform(lo,hi), normal(mu,sigma), "
                                     f"choice(a,b,...) or randint(lo,hi); got {text!r}")])
    kind = "box" if m.group(1) == "uniform" else m.group(1)
    args = tuple(_yaml_value(a.strip(), where) for a in m.group(2).split(",")) \
        if m.group(2).strip() else ()
    want = _DRAWS[m.group(1)]
    if want > 0 and len(args) != want:
        raise ScenarioError([(where, f"{m.group(1)} takes {want} numbers, got {len(args)}")])
    if not args:
        raise ScenarioError([(where, f"{m.group(1)} needs at least one value")])
    if kind != "choice":
        if not all(isinstance(a, int | float) and not isinstance(a, bool)
                   and math.isfinite(a) for a in args):
            raise ScenarioError([(where, f"{m.group(1)} takes finite numbers, got {text!r}")])
        lo, hi = args
        if kind == "box" and not lo < hi:
            raise ScenarioError([(where, f"box needs lo < hi, got {lo:g} and {hi:g}")])
        if kind == "normal" and not hi >= 0:
            raise ScenarioError([(where, f"normal needs sigma >= 0, got {hi:g}")])
        if kind == "randint" and not (isinstance(lo, int) and isinstance(hi, int) and lo <= hi):
            raise ScenarioError([(where, f"randint needs integers lo <= hi, got {text!r}")])
    return Draw(key, kind, args)


def _walk(data: Any, path: tuple[str | int, ...], key: str, option: str,
          create: bool) -> tuple[Any, str | int]:
    """The container holding the last part of ``path`` and that part."""
    node = data
    done = ""
    for i, part in enumerate(path[:-1]):
        nxt = path[i + 1]
        if isinstance(part, int):
            if not isinstance(node, list) or not 0 <= part < len(node):
                size = f"a list of {len(node)}" if isinstance(node, list) else \
                    f"not a list ({type(node).__name__})"
                raise ScenarioError([(f"{option} {key}", f"{done or 'the scenario'}[{part}]: "
                                                         f"no such item ({done} is {size})")])
            node = node[part]
            done += f"[{part}]"
        else:
            if not isinstance(node, dict):
                raise ScenarioError([(f"{option} {key}", f"{done} is not a mapping")])
            if part not in node or node[part] is None:
                if not create:
                    raise ScenarioError([(f"{option} {key}", f"{done + '.' if done else ''}"
                                                             f"{part} is not in the scenario")])
                node[part] = [] if isinstance(nxt, int) else {}
            node = node[part]
            done += ("." if done else "") + part
    last = path[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or not 0 <= last < len(node):
            size = f"a list of {len(node)}" if isinstance(node, list) else "not a list"
            raise ScenarioError([(f"{option} {key}", f"{done}[{last}]: no such item ({done} is "
                                                     f"{size})")])
    elif not isinstance(node, dict):
        raise ScenarioError([(f"{option} {key}", f"{done} is not a mapping")])
    return node, last


def _get(data: Any, key: str, option: str) -> Any:
    node, last = _walk(data, parse_key(key, option), key, option, create=False)
    if isinstance(last, str) and last not in node:
        return None
    return node[last]


def apply_overrides(data: dict[str, Any], overrides: Iterable[tuple[str, Any]],
                    option: str = "--set") -> dict[str, Any]:
    """A copy of a scenario mapping with values set at key paths.

    Missing mappings on the way are created (``field.avoidance.lam`` on a field without
    avoidance), so the schema's own check names what is still missing or unknown; a list
    index must exist.

    Parameters
    ----------
    data : dict
        The scenario mapping, as read from YAML.
    overrides : iterable of (str, Any)
        ``(key path, value)`` pairs, applied in order.
    option : str
        The option or section that gave them, for the messages.

    Returns
    -------
    dict
        The new mapping (``data`` is not changed).
    """
    out = copy.deepcopy(data)
    for key, value in overrides:
        node, last = _walk(out, parse_key(key, option), key, option, create=True)
        node[last] = copy.deepcopy(value)
    return out


def load_mapping(source: str | Path) -> tuple[dict[str, Any], str]:
    """The YAML mapping of a scenario (built-in name or file), checked once.

    Parameters
    ----------
    source : str or Path
        A built-in name or a YAML file.

    Returns
    -------
    data : dict
        The mapping as written (defaults not filled in).
    label : str
        The name or path, for messages.
    """
    text, label = resolve_source(source)
    data = _yaml_value(text, label)
    parse(data, label)
    return data, label


# ----------------------------------------------------------------------------- spec
@dataclass(frozen=True)
class SweepSpec:
    """What a campaign varies.

    Attributes
    ----------
    grid : tuple of (str, tuple)
        ``set`` keys and their values; the grid is their product, in this order.
    draws : tuple of Draw
        Random draws, one per run, in this order.
    seeds : int
        Runs per grid point (>= 1).
    seed : int
        First seed (run ``j`` has seed ``seed + j``).
    shapes : tuple of str
        Disturbance shapes to draw from (:data:`SHAPES`); empty: keep the scenario's.
    """

    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    draws: tuple[Draw, ...] = ()
    seeds: int = 1
    seed: int = 0
    shapes: tuple[str, ...] = ()

    @classmethod
    def build(cls, sets: Sequence[tuple[str, Any]] = (), draws: Sequence[tuple[str, str]] = (),
              seeds: int | None = None, seed: int | None = None,
              shapes: Sequence[str] | None = None, section: dict[str, Any] | None = None,
              ) -> SweepSpec:
        """A spec from the ``sweep:`` section of a scenario and command-line options.

        Options add to the section; a key given in both takes the option's values.

        Parameters
        ----------
        sets : sequence of (str, Any)
            ``--set`` pairs (key, text).
        draws : sequence of (str, str)
            ``--draw`` pairs (key, distribution).
        seeds : int, optional
            ``--seeds``: runs per grid point.
        seed : int, optional
            ``--seed``: the first seed.
        shapes : sequence of str, optional
            ``--shapes``.
        section : dict, optional
            The scenario's ``sweep:`` section (``set``, ``draw``, ``seeds``, ``seed``,
            ``shapes``) as a mapping.

        Returns
        -------
        SweepSpec
            The checked spec.
        """
        sec = section or {}
        grid: dict[str, tuple[Any, ...]] = {}
        for k, v in (sec.get("set") or {}).items():
            parse_key(k, "sweep.set")
            grid[k] = tuple(parse_values(k, v, "sweep.set"))
        for k, v in sets:
            parse_key(k, "--set")
            grid[k] = tuple(parse_values(k, v, "--set"))
        dr: dict[str, Draw] = {}
        for k, v in (sec.get("draw") or {}).items():
            dr[k] = parse_draw(k, v, "sweep.draw")
        for k, v in draws:
            dr[k] = parse_draw(k, v, "--draw")
        both = sorted(set(grid) & set(dr))
        if both:
            raise ScenarioError([("--draw", f"{both[0]} is both set and drawn; give it one way")])
        n_seeds = seeds if seeds is not None else int(sec.get("seeds", 1))
        first = seed if seed is not None else int(sec.get("seed", 0))
        if isinstance(n_seeds, bool) or not 1 <= n_seeds <= MAX_RUNS:
            raise ScenarioError([("--seeds", f"must be from 1 to {MAX_RUNS}, got {n_seeds}")])
        if first < 0:
            raise ScenarioError([("--seed", f"must be >= 0, got {first}")])
        sh = tuple(shapes) if shapes is not None else tuple(sec.get("shapes") or ())
        for s in sh:
            if s not in SHAPES:
                raise ScenarioError([("--shapes", f"unknown shape {s!r}; expected some of "
                                                  f"{', '.join(SHAPES)}")])
        n_grid = math.prod(len(v) for v in grid.values())
        if n_grid * n_seeds > MAX_RUNS:
            raise ScenarioError([("--seeds", f"{n_grid} grid points x {n_seeds} seeds = "
                                             f"{n_grid * n_seeds} runs, more than {MAX_RUNS}")])
        return cls(grid=tuple(grid.items()), draws=tuple(dr.values()), seeds=n_seeds,
                   seed=first, shapes=sh)

    def as_json(self) -> dict[str, Any]:
        """The spec as plain JSON data (for ``sweep.json``).

        Returns
        -------
        dict
            ``set``, ``draw``, ``seeds``, ``seed``, ``shapes``.
        """
        return {"set": {k: list(v) for k, v in self.grid},
                "draw": {d.key: f"{d.kind}({', '.join(map(str, d.args))})" for d in self.draws},
                "seeds": self.seeds, "seed": self.seed, "shapes": list(self.shapes)}


@dataclass(frozen=True)
class SweepTask:
    """One run of a campaign.

    Attributes
    ----------
    index : int
        Position in the campaign (grid point major, seed minor).
    run_id : str
        Hash of the base scenario, duration, overrides and seed (16 hex digits).
    seed : int
        The run's seed.
    overrides : tuple of (str, Any)
        Key paths and values that make this run from the base scenario.
    params : dict
        Columns of the parameters (vectors split into ``key[i]`` columns).
    data : dict
        The run's whole scenario mapping.
    duration : float or None
        ``--duration``, s.
    replay : str
        The ``vfnav run`` line that replays the run alone.
    """

    index: int
    run_id: str
    seed: int
    overrides: tuple[tuple[str, Any], ...]
    params: dict[str, Any]
    data: dict[str, Any]
    duration: float | None
    replay: str


def _canonical(x: Any) -> str:
    return json.dumps(x, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _draw_value(d: Draw, current: Any, rng: np.random.Generator) -> Any:
    if d.kind == "choice":
        return copy.deepcopy(d.args[int(rng.integers(len(d.args)))])
    if d.kind == "randint":
        return int(rng.integers(d.args[0], d.args[1] + 1))
    n = len(current) if isinstance(current, list) else None
    size = 1 if n is None else n
    a, b = float(d.args[0]), float(d.args[1])
    vals = rng.uniform(a, b, size) if d.kind == "box" else rng.normal(a, b, size)
    out = [float(v) for v in vals]
    return out[0] if n is None else out


def _channels(data: dict[str, Any], item: dict[str, Any]) -> int:
    robot = data.get("robot", {})
    inp = item.get("input")
    if robot.get("type") in ("single_integrator", "double_integrator"):
        return int(robot.get("dim", 2 if robot.get("type") == "single_integrator" else 3))
    if inp == "thrust":
        return 1
    if inp in ("force", "body_rates"):
        return 3
    return 2


def _bound_of(item: dict[str, Any]) -> float:
    if "bound" in item:
        return float(item["bound"])
    vec = item.get("vector", item.get("amplitude", [0.0]))
    return float(np.linalg.norm(np.asarray(vec, dtype=np.float64)))


def _shape_item(item: dict[str, Any], shape: str, n: int, rng: np.random.Generator
                ) -> dict[str, Any]:
    """A disturbance item of ``shape`` with the same input, start and bound."""
    bound = _bound_of(item)
    base = {"input": item["input"]}
    if "start" in item:
        base["start"] = item["start"]
    u = rng.standard_normal(n)
    u = u / max(float(np.linalg.norm(u)), 1e-300)
    if shape in ("random", "sphere"):
        out = {"type": "random_bounded", **base, "bound": bound,
               "hold": float(item.get("hold", 0.1)), "seed": int(rng.integers(2**31))}
        if shape == "sphere":
            out["on_sphere"] = True
        return out
    if shape == "away":
        return {"type": "away_from_curve", **base, "bound": bound}
    if shape == "constant":
        return {"type": "constant", **base, "vector": [float(bound * c) for c in u]}
    lo, hi = SINUSOID_FREQUENCIES
    f = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return {"type": "sinusoid", **base, "amplitude": [float(bound * c) for c in u],
            "frequency": f, "phase": float(rng.uniform(0.0, 2.0 * math.pi))}


def _columns(key: str, value: Any) -> dict[str, Any]:
    """Parameter columns of one override: numbers as they are, vectors split, others JSON."""
    if isinstance(value, bool) or isinstance(value, int | float) or value is None:
        return {key: value}
    if isinstance(value, str):
        return {key: value}
    if isinstance(value, list) and all(isinstance(v, int | float) and not isinstance(v, bool)
                                       for v in value):
        return {f"{key}[{i}]": v for i, v in enumerate(value)}
    if isinstance(value, dict) and "type" in value:   # a disturbance shape
        return {f"{key}.type": value["type"], key: _canonical(value)}
    return {key: _canonical(value)}


def _flow(value: Any) -> str:
    """A value as one line of YAML flow text, read back exactly by the loader."""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in value.items()) + "}"
    return json.dumps(value)


def _quote(s: str) -> str:
    import shlex

    return shlex.quote(s)


def replay_command(source: str, overrides: Sequence[tuple[str, Any]],
                   duration: float | None) -> str:
    """The ``vfnav run`` line that runs one campaign run alone.

    Parameters
    ----------
    source : str
        The base scenario (name or file).
    overrides : sequence of (str, Any)
        The run's key paths and values.
    duration : float or None
        ``--duration``, s.

    Returns
    -------
    str
        A shell command line.
    """
    parts = ["vfnav", "run", _quote(source)]
    if duration is not None:
        parts += ["--duration", repr(float(duration))]
    for k, v in overrides:
        parts += ["--set", _quote(f"{k}={_flow(v)}")]
    return " ".join(parts)


def plan(data: dict[str, Any], spec: SweepSpec, *, source: str,
         duration: float | None = None) -> list[SweepTask]:
    """Every run of a campaign, each checked by :func:`vfnav.scenarios.parse`.

    Parameters
    ----------
    data : dict
        The base scenario mapping (its ``sweep:`` section is left out of the runs).
    spec : SweepSpec
        What varies.
    source : str
        The base scenario's name or file (for messages and the replay line).
    duration : float, optional
        ``--duration``, s.

    Returns
    -------
    list of SweepTask
        In order: grid points (the last ``set`` key fastest), then seeds.

    Raises
    ------
    ScenarioError
        For the first run whose scenario does not check, naming the key.
    """
    import itertools

    base = {k: v for k, v in data.items() if k != "sweep"}
    if duration is not None:
        base = apply_overrides(base, [("time.duration", float(duration))], "--duration")
    base_hash = hashlib.sha256(_canonical(base).encode()).hexdigest()
    keys = [k for k, _ in spec.grid]
    named = set(keys) | {d.key for d in spec.draws}
    dist = base.get("disturbances") or []
    tasks: list[SweepTask] = []
    checked: dict[str, bool] = {}
    for point in itertools.product(*[v for _, v in spec.grid]):
        for j in range(spec.seeds):
            seed = spec.seed + j
            rng = np.random.default_rng(seed)
            ov: list[tuple[str, Any]] = list(zip(keys, point, strict=True))
            cur = apply_overrides(base, ov)
            for d in spec.draws:
                v = _draw_value(d, _get(cur, d.key, "--draw"), rng)
                ov.append((d.key, v))
                cur = apply_overrides(cur, [(d.key, v)], "--draw")
            for i, item in enumerate(cur.get("disturbances") or []):
                k = f"disturbances[{i}]"
                if spec.shapes and k not in named and isinstance(item, dict):
                    shape = spec.shapes[int(rng.integers(len(spec.shapes)))]
                    new = _shape_item(item, shape, _channels(cur, item), rng)
                    ov.append((k, new))
                    cur = apply_overrides(cur, [(k, new)])
            if spec.seeds > 1 or spec.draws or spec.shapes:
                for i, item in enumerate(cur.get("disturbances") or []):
                    k = f"disturbances[{i}].seed"
                    if (isinstance(item, dict) and item.get("type") == "random_bounded"
                            and k not in named and f"disturbances[{i}]" not in named
                            and not (spec.shapes and i < len(dist))):
                        s = int(rng.integers(2**31))
                        ov.append((k, s))
                        cur = apply_overrides(cur, [(k, s)])
            ident = _canonical({"base": base_hash, "overrides": ov, "seed": seed})
            run_id = hashlib.sha256(ident.encode()).hexdigest()[:16]
            key = _canonical(cur)
            if key not in checked:   # refuse a bad value before any work
                parse(cur, f"{source} (sweep run {len(tasks)}: "
                           f"{', '.join(f'{k}={_flow(v)}' for k, v in ov) or 'base'})")
                checked[key] = True
            params: dict[str, Any] = {}
            for k, v in ov:
                params.update(_columns(k, v))
            tasks.append(SweepTask(index=len(tasks), run_id=run_id, seed=seed,
                                   overrides=tuple(ov), params=params, data=cur,
                                   duration=duration,
                                   replay=replay_command(source, ov, duration)))
    return tasks


# ------------------------------------------------------------------------- one run
#: Metrics that are not a number: their column types.
_BOOL_METRICS = ("finite", "converged", "finished", "blocked")
_INT_METRICS = ("branch_switches",)
_STR_METRICS = ("contour_directions",)
#: Metrics left out of the table: the wall time and the compile time differ from one machine
#: (and run, and cache) to another, and result files of the same campaign are identical on
#: every engine.
_LEFT_OUT = ("wall_time", "compile_time")
#: Columns every result row has, before the parameters and the metrics.
RESULT_COLUMNS = ("index", "run_id", "seed", "status", "why", "bound_held", "bound_ratio",
                  "replay")


def _check_names(checks: Sequence[dict[str, Any]]) -> list[str]:
    """The names :func:`vfnav.scenarios.metrics.evaluate_checks` gives the checks."""
    out: list[str] = []
    for ck in checks:
        name = ck.get("name") or (f"{ck['run']}/{ck['metric']}" if ck.get("run")
                                  else ck["metric"])
        base, k = name, 2
        while name in out:
            name = f"{base}_{k}"
            k += 1
        out.append(name)
    return out


def _row(task: SweepTask, metrics: dict[str, Any] | None, status: str, why: str
         ) -> dict[str, Any]:
    from .metrics import METRICS

    row: dict[str, Any] = {"index": task.index, "run_id": task.run_id, "seed": task.seed,
                           "status": status, "why": why}
    m = metrics or {}
    bound, dmax = m.get("distance_bound"), m.get("distance_max_after_convergence")
    if bound is None or metrics is None:
        held = None
    else:
        held = bool(dmax is not None and dmax <= bound)
    row["bound_held"] = held
    row["bound_ratio"] = (dmax / bound if bound and dmax is not None else None)
    row["replay"] = task.replay
    row.update(task.params)
    for name in METRICS:
        if name in _LEFT_OUT:
            continue
        v = m.get(name)
        if isinstance(v, list):
            v = ";".join(map(str, v))
        row[name] = v
    checks = m.get("checks", {})
    for name in _check_names(task.data.get("checks") or []):
        row[f"check.{name}"] = checks.get(name, {}).get("passed") if metrics else None
    return row


def execute_run(task: SweepTask) -> dict[str, Any]:
    """Run one campaign run through :func:`vfnav.scenarios.simulate_scenario`.

    Parameters
    ----------
    task : SweepTask
        The run.

    Returns
    -------
    dict
        Its result row: the columns of :data:`RESULT_COLUMNS`, the parameters, every metric of
        :data:`vfnav.scenarios.METRICS` but the wall and compile times, and ``check.<name>``
        per check.
        ``status`` is the scenario's (``ok``, ``failed_checks``, ``diverged``), or ``error``
        when the run raised (``why`` has the exception).
    """
    from .runner import simulate_scenario

    try:
        scn = parse(task.data, f"sweep run {task.index}")
        out = simulate_scenario(scn, duration=task.duration)
    except Exception as exc:  # a run that fails is recorded, the campaign goes on
        return _row(task, None, "error", f"{type(exc).__name__}: {exc}")
    m = out.metrics
    return _row(task, m, m["status"], "; ".join(m.get("why", [])))


# ------------------------------------------------------------------------ the table
def _schema(tasks: Sequence[SweepTask]) -> Any:
    """The Arrow schema of the result rows (fixed before any run, so every part agrees)."""
    import pyarrow as pa

    from .metrics import METRICS

    fields: list[Any] = [pa.field("index", pa.int64()), pa.field("run_id", pa.string()),
                         pa.field("seed", pa.int64()), pa.field("status", pa.string()),
                         pa.field("why", pa.string()), pa.field("bound_held", pa.bool_()),
                         pa.field("bound_ratio", pa.float64()), pa.field("replay", pa.string())]
    kinds: dict[str, set[type]] = {}
    for t in tasks:
        for k, v in t.params.items():
            kinds.setdefault(k, set()).add(type(v))
    for k, ts in kinds.items():
        if ts <= {bool}:
            typ = pa.bool_()
        elif ts <= {int}:
            typ = pa.int64()
        elif ts <= {int, float}:
            typ = pa.float64()
        else:
            typ = pa.string()
        fields.append(pa.field(k, typ))
    for name in METRICS:
        if name in _LEFT_OUT:
            continue
        typ = pa.bool_() if name in _BOOL_METRICS else pa.int64() if name in _INT_METRICS \
            else pa.string() if name in _STR_METRICS else pa.float64()
        fields.append(pa.field(name, typ))
    for name in _check_names(tasks[0].data.get("checks") or []) if tasks else []:
        fields.append(pa.field(f"check.{name}", pa.bool_()))
    return pa.schema(fields)


def _table(rows: Sequence[dict[str, Any]], schema: Any) -> Any:
    import pyarrow as pa

    cols = {}
    for f in schema:
        vals = [r.get(f.name) for r in rows]
        if pa.types.is_string(f.type):
            vals = [v if v is None or isinstance(v, str) else _canonical(v) for v in vals]
        elif pa.types.is_floating(f.type):
            vals = [None if v is None else float(v) for v in vals]
        cols[f.name] = pa.array(vals, type=f.type)
    return pa.table(cols, schema=schema)


def _write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _write_parquet(table: Any, path: Path) -> None:
    import pyarrow.parquet as pq

    _write_atomic(path, lambda p: pq.write_table(table, p, compression="zstd"))


def read_results(folder: str | Path) -> Any:
    """The result table of a campaign folder, as a pandas DataFrame in run order.

    Reads ``results.parquet``, or the part files of a campaign that has not finished.

    Parameters
    ----------
    folder : str or Path
        The campaign folder.

    Returns
    -------
    pandas.DataFrame
        One row per finished run.
    """
    import pandas as pd
    import pyarrow.parquet as pq

    folder = Path(folder)
    res = folder / "results.parquet"
    if res.is_file():
        return pd.read_parquet(res)
    parts = sorted((folder / "parts").glob("*.parquet"))
    if not parts:
        return pd.DataFrame()
    import pyarrow as pa

    table = pa.concat_tables([pq.read_table(p) for p in parts])
    return table.to_pandas().sort_values("index").reset_index(drop=True)


# --------------------------------------------------------------------------- engines
def _engine_local(tasks: Sequence[SweepTask], workers: int,
                  on_row: Callable[[dict[str, Any]], None]) -> None:
    """Runs on a process pool (``forkserver`` where there is one, else ``spawn``)."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    if workers == 1:
        for t in tasks:
            on_row(execute_run(t))
        return
    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context(method))
    try:
        todo = list(tasks)
        pending: set[Any] = set()
        while todo or pending:   # at most 2 runs queued per worker: an interrupt loses little
            while todo and len(pending) < 2 * workers:
                pending.add(ex.submit(execute_run, todo.pop(0)))
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                on_row(f.result())
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


#: Ray's switch that keeps a cluster on this machine on the loopback interface (see
#: :func:`_engine_ray`).
_RAY_LOOPBACK = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def _loopback_host(address: str | None) -> bool:
    """True for no address (a cluster started here) or one on 127.0.0.1 / localhost."""
    if not address:
        return True
    host = address.split("://")[-1].rsplit(":", 1)[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1")


ADDRESS_TIMEOUT = 10.0
"""Seconds to wait for a TCP connection to ``--address`` before refusing it."""


def _check_reachable(address: str) -> None:
    """Refuse an ``--address`` whose head does not accept a TCP connection.

    ``ray.init`` on an address where nothing listens neither fails nor returns; this check
    makes that a clear error before any work. ``auto`` (Ray's own lookup) is left to Ray.
    """
    if address == "auto":
        return
    hostport = address.split("://")[-1]
    host, sep, port = hostport.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ScenarioError([("--address", f"expected HOST:PORT of a Ray head (or 'auto'), "
                                           f"got {address!r}")])
    try:
        socket.create_connection((host, int(port)), timeout=ADDRESS_TIMEOUT).close()
    except OSError as exc:
        raise ScenarioError([("--address", f"no Ray head answers at {host}:{port} "
                                           f"({exc.strerror or exc}); start one with "
                                           f"`ray start --head` or check the address")]) from None


def _engine_ray(tasks: Sequence[SweepTask], workers: int, address: str | None,
                on_row: Callable[[dict[str, Any]], None]) -> None:
    """Runs as Ray tasks: on the cluster at ``address``, or on a local one started here.

    On Linux Ray replaces 127.0.0.1 by the machine's routable address and its servers listen
    on every interface, unless it runs as a one-machine cluster (``RAY_ENABLE_WINDOWS_OR_OSX_
    CLUSTER=0``, read at import by this process and by the processes Ray starts). For a
    cluster started here, or one at a loopback address, that switch is set for the duration
    of the campaign, so that the local cluster listens on 127.0.0.1 only and the driver
    registers as 127.0.0.1 like the head it joins.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    loopback = _loopback_host(address)
    saved = os.environ.get(_RAY_LOOPBACK)
    if loopback:
        os.environ[_RAY_LOOPBACK] = "0"
    try:
        import ray
        from ray._private import ray_constants
    except ImportError:
        raise ScenarioError([("--engine", 'ray needs the ray package: pip install '
                                          '"vfnav[ray]"')]) from None
    saved_constant = ray_constants.ENABLE_RAY_CLUSTER
    if loopback:               # ray imported earlier in this process read the variable then
        ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False,
                     _node_ip_address="127.0.0.1", log_to_driver=False)
        try:
            remote = ray.remote(num_cpus=1, max_retries=0)(execute_run)
            todo = list(tasks)
            n_cpu = max(1, int(ray.cluster_resources().get("CPU", workers)))
            pending: list[Any] = []
            while todo or pending:
                while todo and len(pending) < 2 * n_cpu:
                    pending.append(remote.remote(todo.pop(0)))
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    on_row(ray.get(ref))
        finally:
            ray.shutdown()
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = saved_constant
        if saved is None:
            os.environ.pop(_RAY_LOOPBACK, None)
        else:
            os.environ[_RAY_LOOPBACK] = saved


# ----------------------------------------------------------------------------- run
@dataclass
class SweepResult:
    """What a campaign did.

    Attributes
    ----------
    folder : Path
        The campaign folder.
    total : int
        Runs in the campaign.
    executed : list of str
        ``run_id`` of the runs this call ran.
    skipped : int
        Runs already done (part files found).
    rows : list of dict
        Every row, in run order.
    summary : str
        The summary table (markdown).
    figures : list of Path
        The figures written.
    """

    folder: Path
    total: int
    executed: list[str] = field(default_factory=list)
    skipped: int = 0
    rows: list[dict[str, Any]] = field(default_factory=list)
    summary: str = ""
    figures: list[Path] = field(default_factory=list)

    @property
    def errors(self) -> int:
        """Runs that ended with an internal error."""
        return sum(r.get("status") == "error" for r in self.rows)


def _manifest(source: str, spec: SweepSpec, duration: float | None, tasks: Sequence[SweepTask],
              schema: Any, base: dict[str, Any]) -> dict[str, Any]:
    return {"vfnav_sweep": 1, "scenario": source, "duration": duration,
            "base_sha256": hashlib.sha256(_canonical(base).encode()).hexdigest(),
            "spec": spec.as_json(), "runs": len(tasks), "columns": schema.names}


def run_sweep(data: dict[str, Any], spec: SweepSpec, out: str | Path, *, source: str,
              duration: float | None = None, engine: str = "local", workers: int | None = None,
              address: str | None = None, progress: bool = False,
              tasks: Sequence[SweepTask] | None = None) -> SweepResult:
    """Run a campaign into a folder, skipping the runs already done there.

    Parameters
    ----------
    data : dict
        The base scenario mapping (:func:`load_mapping`).
    spec : SweepSpec
        What varies.
    out : str or Path
        The campaign folder (created; a folder holding another campaign is refused).
    source : str
        The base scenario's name or file.
    duration : float, optional
        ``--duration``, s.
    engine : {"local", "ray"}
        A process pool here, or Ray.
    workers : int, optional
        Processes of the local pool, or CPUs of the local Ray cluster (default: the CPUs of
        this machine).
    address : str, optional
        Address of a running Ray cluster (``host:port``); default: start one here on
        127.0.0.1 and stop it at the end.
    progress : bool
        A progress bar over runs on stderr, with the time left.
    tasks : sequence of SweepTask, optional
        The runs, when already planned (:func:`plan`).

    Returns
    -------
    SweepResult
        Counts, rows, summary and figures.
    """
    from .sweep_report import write_report

    if engine not in ENGINES:
        raise ScenarioError([("--engine", f"expected one of {', '.join(ENGINES)}, got "
                                          f"{engine!r}")])
    if engine != "ray" and address:
        raise ScenarioError([("--address", "is for --engine ray")])
    if address:
        _check_reachable(address)
    n_workers = workers if workers is not None else (os.cpu_count() or 1)
    if isinstance(n_workers, bool) or n_workers < 1:
        raise ScenarioError([("--workers", f"must be >= 1, got {n_workers}")])
    if tasks is None:
        tasks = plan(data, spec, source=source, duration=duration)
    folder = Path(out)
    schema = _schema(tasks)
    base = {k: v for k, v in data.items() if k != "sweep"}
    manifest = _manifest(source, spec, duration, tasks, schema, base)
    mpath = folder / "sweep.json"
    if mpath.is_file():
        try:
            old = json.loads(mpath.read_text("utf-8"))
        except (OSError, ValueError):
            old = None
        if old != manifest:
            raise ScenarioError([("--out", f"{folder} holds another campaign (its sweep.json "
                                           f"differs): use another folder")])
    elif folder.exists() and any(folder.iterdir()):
        raise ScenarioError([("--out", f"{folder} is not empty and holds no campaign")])
    try:
        (folder / "parts").mkdir(parents=True, exist_ok=True)
        (folder / "runs").mkdir(exist_ok=True)
        _write_atomic(mpath, lambda p: p.write_text(json.dumps(manifest, indent=1), "utf-8"))
    except OSError as exc:
        raise ScenarioError([("--out", f"cannot write {folder}: {exc.strerror or exc}")]) \
            from None
    import pyarrow.parquet as pq

    done: dict[str, dict[str, Any]] = {}
    for t in tasks:
        p = folder / "parts" / f"{t.run_id}.parquet"
        if p.is_file():
            try:
                row = pq.read_table(p).to_pylist()[0]
            except Exception:  # a damaged part (should not happen: parts are atomic) is redone
                continue
            if row.get("status") != "error":
                done[t.run_id] = row
    todo = [t for t in tasks if t.run_id not in done]
    result = SweepResult(folder=folder, total=len(tasks), skipped=len(done))
    by_id = {t.run_id: t for t in tasks}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), initial=len(done), unit="run", file=sys.stderr,
                   desc=str(manifest["scenario"]), dynamic_ncols=True)

    def on_row(row: dict[str, Any]) -> None:
        t = by_id[row["run_id"]]
        _write_atomic(folder / "runs" / f"{t.run_id}.yaml",
                      lambda p: p.write_text(yaml.safe_dump(t.data, sort_keys=False),
                                             "utf-8"))
        _write_parquet(_table([row], schema), folder / "parts" / f"{t.run_id}.parquet")
        done[t.run_id] = row
        result.executed.append(t.run_id)
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(row["status"])

    t0 = time.perf_counter()
    try:
        if todo:
            if engine == "local":
                _engine_local(todo, min(n_workers, len(todo)), on_row)
            else:
                _engine_ray(todo, n_workers, address, on_row)
    finally:
        if bar is not None:
            bar.close()
    rows = [done[t.run_id] for t in tasks]
    result.rows = rows
    _write_parquet(_table(rows, schema), folder / "results.parquet")
    result.summary, result.figures = write_report(rows, tasks, folder, spec,
                                                  wall=time.perf_counter() - t0,
                                                  executed=len(result.executed))
    return result
