"""The summary and figures of a campaign (:mod:`vfnav.scenarios.sweep`).

``summary.md``: status counts; the fraction of runs that stayed inside the scenario's
ultimate bound, with its 95 % Wilson score interval; the pass fraction of each check; the
distribution of each metric; the fraction inside the bound per grid point. Figures (PNG,
matplotlib's object API on the Agg canvas):

- ``distance_vs_bound.png``: the distribution of ``max D`` after convergence against the
  bound (or of their ratio when the bound changes from run to run), and the fraction inside
  the bound with its interval per grid point;
- ``metrics.png``: the distributions of the main metrics;
- ``heatmap.png``: over the first two swept keys, the fraction inside the bound (or the mean
  of ``max D`` after convergence without a bound) and the mean of ``max D``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["wilson_interval", "summary_text", "write_report"]

#: Normal quantile of the two-sided 95 % intervals.
Z95 = 1.959963984540054
#: Metrics drawn in ``metrics.png`` (those that have values).
_MAIN = ("distance_max_after_convergence", "distance_final", "time_to_converge",
         "speed_error_rms", "distance_max", "obstacle_clearance_min")


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n``.

    Chosen over the normal (Wald) interval because it stays inside [0, 1] and keeps close to
    its nominal coverage when ``k`` is 0 or ``n`` (a bound that always holds).

    Parameters
    ----------
    k : int
        Successes (runs inside the bound), ``0 <= k <= n``.
    n : int
        Trials (runs), >= 0.
    z : float
        Normal quantile (default: 95 % two-sided).

    Returns
    -------
    tuple of float
        ``(low, high)``; ``(0, 1)`` for ``n = 0``.
    """
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def _num(rows: Sequence[dict[str, Any]], key: str) -> np.ndarray:
    vals = [r.get(key) for r in rows]
    return np.array([float(v) for v in vals if isinstance(v, int | float)
                     and not isinstance(v, bool) and math.isfinite(float(v))])


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def _grid_keys(tasks: Sequence[Any], spec: Any) -> list[str]:
    """Columns of the swept keys that are numbers (a vector key gives no heat-map axis)."""
    keys = []
    for k, _ in spec.grid:
        if tasks and k in tasks[0].params and isinstance(tasks[0].params[k], int | float):
            keys.append(k)
    return keys


def _held(rows: Sequence[dict[str, Any]]) -> tuple[int, int]:
    known = [r["bound_held"] for r in rows if r.get("bound_held") is not None]
    return sum(bool(v) for v in known), len(known)


def summary_text(rows: Sequence[dict[str, Any]], tasks: Sequence[Any], spec: Any, *,
                 scenario: str, wall: float, executed: int) -> str:
    """The summary of a campaign as markdown.

    Parameters
    ----------
    rows : sequence of dict
        The result rows, in run order.
    tasks : sequence of SweepTask
        The runs.
    spec : SweepSpec
        What varied.
    scenario : str
        The base scenario.
    wall : float
        Seconds this call took.
    executed : int
        Runs this call ran (the others were done before).

    Returns
    -------
    str
        Markdown text.
    """
    from .metrics import METRICS

    n = len(rows)
    out = [f"# Campaign: {scenario}", "",
           f"{n} runs ({executed} run now in {wall:.1f} s, {n - executed} done before); "
           f"grid: {', '.join(f'{k} ({len(v)} values)' for k, v in spec.grid) or 'none'}; "
           f"draws: {', '.join(f'{d.key} ~ {d.kind}{d.args}' for d in spec.draws) or 'none'}; "
           f"seeds: {spec.seeds} from {spec.seed}; "
           f"disturbance shapes: {', '.join(spec.shapes) or 'the scenario' + chr(39) + 's'}.",
           ""]
    status: dict[str, int] = {}
    for r in rows:
        status[r["status"]] = status.get(r["status"], 0) + 1
    out.append("Status: " + ", ".join(f"{k} {v}" for k, v in sorted(status.items())) + ".")
    out.append("")
    k, m = _held(rows)
    if m:
        lo, hi = wilson_interval(k, m)
        bounds = _num(rows, "distance_bound")
        ratio = _num(rows, "bound_ratio")
        never = sum(r.get("bound_held") is False and r.get("distance_max_after_convergence")
                    is None for r in rows)
        b_txt = f"{bounds.min():.4g} m" if bounds.size and np.ptp(bounds) == 0 else \
            (f"{bounds.min():.4g} to {bounds.max():.4g} m" if bounds.size else "-")
        out += ["## Inside the bound", "",
                "| bound | runs | inside | fraction | 95 % Wilson interval | never converged | "
                "largest max D / bound |", "|---|---|---|---|---|---|---|",
                f"| {b_txt} | {m} | {k} | {k / m:.3f} | [{lo:.3f}, {hi:.3f}] | {never} | "
                f"{_fmt(float(ratio.max()) if ratio.size else None)} |", "",
                "Inside: `distance_max_after_convergence <= distance_bound` (D entered the "
                "bound and stayed below it from `convergence.settle` s after); a run that never "
                "converged counts as outside.", ""]
    check_cols = [c for c in (rows[0] if rows else {}) if c.startswith("check.")]
    if check_cols:
        out += ["## Checks", "", "| check | passed | runs | fraction | 95 % Wilson interval |",
                "|---|---|---|---|---|"]
        for c in check_cols:
            vals = [r[c] for r in rows if r.get(c) is not None]
            kk, nn = sum(bool(v) for v in vals), len(vals)
            lo, hi = wilson_interval(kk, nn)
            frac = f"{kk / nn:.3f}" if nn else "-"
            out.append(f"| {c[6:]} | {kk} | {nn} | {frac} | [{lo:.3f}, {hi:.3f}] |")
        out.append("")
    out += ["## Metrics", "", "| metric | unit | runs | mean | median | 95th pct | min | max |",
            "|---|---|---|---|---|---|---|---|"]
    for name, md in METRICS.items():
        a = _num(rows, name)
        if not a.size or name in ("v_m",):
            continue
        out.append(f"| {name} | {md.unit or '-'} | {a.size} | {a.mean():.4g} | "
                   f"{np.median(a):.4g} | {np.percentile(a, 95):.4g} | {a.min():.4g} | "
                   f"{a.max():.4g} |")
    out.append("")
    gk = _grid_keys(tasks, spec)
    if gk and m:
        out += ["## Per grid point", "",
                "| " + " | ".join(gk) + " | runs | inside | 95 % Wilson interval | "
                "mean max D after convergence |", "|" + "---|" * (len(gk) + 4)]
        groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
        for r in rows:
            groups.setdefault(tuple(r.get(c) for c in gk), []).append(r)
        for key, rs in list(groups.items())[:200]:
            kk, nn = _held(rs)
            lo, hi = wilson_interval(kk, nn)
            d = _num(rs, "distance_max_after_convergence")
            out.append("| " + " | ".join(_fmt(v) for v in key) +
                       f" | {len(rs)} | {kk}/{nn} | [{lo:.3f}, {hi:.3f}] | "
                       f"{_fmt(float(d.mean()) if d.size else None)} |")
        out.append("")
    out += ["Replay any run alone: its `replay` column (a `vfnav run ... --set ...` line), or "
            "`vfnav run runs/<run_id>.yaml`.", ""]
    return "\n".join(out)


def _distance_figure(rows: Sequence[dict[str, Any]], tasks: Sequence[Any], spec: Any) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), layout="constrained")
    ax, ax2 = fig.subplots(1, 2)
    bounds = _num(rows, "distance_bound")
    fixed = bounds.size and np.ptp(bounds) == 0
    if fixed:
        d = _num(rows, "distance_max_after_convergence")
        ax.hist(d, bins=30, color="tab:blue", alpha=0.8)
        ax.axvline(bounds[0], color="tab:red", lw=2, label=f"bound {bounds[0]:.3g} m")
        ax.set_xlabel("max D after convergence (m)")
    else:
        d = _num(rows, "bound_ratio")
        ax.hist(d, bins=30, color="tab:blue", alpha=0.8)
        ax.axvline(1.0, color="tab:red", lw=2, label="bound")
        ax.set_xlabel("max D after convergence / bound")
    ax.set_ylabel("runs")
    ax.legend()
    ax.set_title(f"{len(d)} converged runs of {len(rows)}")
    gk = _grid_keys(tasks, spec)
    groups: dict[Any, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(r.get(gk[0]) if gk else "all", []).append(r)
    xs, fr, lo, hi = [], [], [], []
    for key, rs in groups.items():
        k, n = _held(rs)
        if not n:
            continue
        a, b = wilson_interval(k, n)
        xs.append(key)
        fr.append(k / n)
        lo.append(k / n - a)
        hi.append(b - k / n)
    if xs:
        pos = np.arange(len(xs)) if not gk else np.asarray(xs, dtype=float)
        ax2.errorbar(pos, fr, yerr=[lo, hi], fmt="o", capsize=4, color="tab:green")
        if not gk:
            ax2.set_xticks(pos, [str(x) for x in xs])
        ax2.set_xlabel(gk[0] if gk else "")
    ax2.set_ylim(-0.05, 1.05)
    ax2.set_ylabel("fraction inside the bound")
    ax2.set_title("95 % Wilson intervals")
    return fig


def _metrics_figure(rows: Sequence[dict[str, Any]]) -> Any:
    from matplotlib.figure import Figure

    from .metrics import METRICS

    names = [n for n in _MAIN if _num(rows, n).size]
    if not names:
        return None
    fig = Figure(figsize=(3.3 * len(names), 3), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(names)))
    for ax, name in zip(axes, names, strict=True):
        ax.hist(_num(rows, name), bins=30, color="tab:gray")
        unit = METRICS[name].unit
        ax.set_xlabel(f"{name} ({unit})" if unit else name, fontsize=8)
    axes[0].set_ylabel("runs")
    return fig


def _heatmap_figure(rows: Sequence[dict[str, Any]], tasks: Sequence[Any], spec: Any) -> Any:
    from matplotlib.figure import Figure

    gk = _grid_keys(tasks, spec)
    if len(gk) < 2:
        return None
    a, b = gk[0], gk[1]
    xa = sorted({r[a] for r in rows})
    xb = sorted({r[b] for r in rows})
    has_bound = _held(rows)[1] > 0
    frac = np.full((len(xb), len(xa)), np.nan)
    mean = np.full((len(xb), len(xa)), np.nan)
    for i, vb in enumerate(xb):
        for j, va in enumerate(xa):
            rs = [r for r in rows if r[a] == va and r[b] == vb]
            k, n = _held(rs)
            if n:
                frac[i, j] = k / n
            d = _num(rs, "distance_max_after_convergence")
            if d.size:
                mean[i, j] = d.mean()
    panels = ([(frac, "fraction inside the bound", "RdYlGn", (0, 1))] if has_bound else []) + \
        [(mean, "mean max D after convergence (m)", "viridis", None)]
    fig = Figure(figsize=(5.5 * len(panels), 4.5), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(panels)))
    for ax, (z, title, cmap, lim) in zip(axes, panels, strict=True):
        im = ax.imshow(z, origin="lower", aspect="auto", cmap=cmap,
                       vmin=None if lim is None else lim[0], vmax=None if lim is None else lim[1])
        ax.set_xticks(range(len(xa)), [f"{v:.3g}" for v in xa], rotation=45)
        ax.set_yticks(range(len(xb)), [f"{v:.3g}" for v in xb])
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        ax.set_title(title)
        fig.colorbar(im, ax=ax)
    return fig


def write_report(rows: Sequence[dict[str, Any]], tasks: Sequence[Any], folder: Path,
                 spec: Any, *, wall: float, executed: int) -> tuple[str, list[Path]]:
    """Write ``summary.md`` and the figures of a campaign into its folder.

    Parameters
    ----------
    rows : sequence of dict
        The result rows, in run order.
    tasks : sequence of SweepTask
        The runs.
    folder : Path
        The campaign folder.
    spec : SweepSpec
        What varied.
    wall : float
        Seconds this call took.
    executed : int
        Runs this call ran.

    Returns
    -------
    summary : str
        The markdown text.
    figures : list of Path
        The PNG files written.
    """
    import json

    scenario = json.loads((folder / "sweep.json").read_text("utf-8"))["scenario"]
    text = summary_text(rows, tasks, spec, scenario=scenario, wall=wall, executed=executed)
    (folder / "summary.md").write_text(text, "utf-8")
    figs = []
    for name, fig in (("distance_vs_bound.png", _distance_figure(rows, tasks, spec)
                       if _held(rows)[1] else None),
                      ("metrics.png", _metrics_figure(rows)),
                      ("heatmap.png", _heatmap_figure(rows, tasks, spec))):
        if fig is not None:
            fig.savefig(folder / name, dpi=100)
            figs.append(folder / name)
    return text, figs
