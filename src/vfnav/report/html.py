"""Writing ``report.html`` (one file, plus the PNG/GIF files of the run folder)."""

from __future__ import annotations

import html
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["write_report", "TIMESERIES_LAYOUT", "viewer_data"]

#: Points per polyline sent to the 3D view at most.
MAX_POINTS = 1500

TIMESERIES_LAYOUT = """\
timeseries.npz (open with numpy.load): for each trace T (a run label, or RUN#k for the k-th
start of a run), arrays named T/<name>:
  T/t           (K,)            times, s (controller rate)
  T/x           (K, state_dim)  states: quadcopter [p, v, R row-major]; ground robots
                                [x, y, yaw]; integrators p (and v); arm joint angles
  T/position    (K, n)          the guided point (control point of ground robots)
  T/u           (K, m)          applied input (command + disturbance, saturation, failures)
  T/u_command   (K, m)          commanded input
  T/D           (K,)            distance to the curve (global closest point)
  T/D_o         (K,)            distance to the obstacles present (scenarios with obstacles)
  T/signals/S   (K, ...)        controller signals: D (as the field saw it), s, Phi, eta,
                                speed_error, beta, thrust, body_rates, R_r, a_d, Phi_T_norm...
  T/extras/E    (K, ...)        tool (arm tool position), x_v (virtual point), reference
and 'traces', the list of trace names."""

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:#222;
background:#fafafa}
header{background:#233;color:#fff;padding:14px 24px}
header h1{margin:0;font-size:20px} header p{margin:4px 0 0;font-size:13px;color:#cde}
main{padding:12px 24px;max-width:1200px}
section{background:#fff;border:1px solid #ddd;border-radius:6px;margin:14px 0;padding:10px 16px}
h2{font-size:16px;margin:6px 0 10px}
table{border-collapse:collapse;font-size:13px} td,th{border-bottom:1px solid #eee;
padding:3px 10px;text-align:left} th{background:#f3f3f3}
.pass{color:#176f2c;font-weight:600}.fail{color:#b00020;font-weight:600}
.skip{color:#777}
.badge{display:inline-block;padding:2px 10px;border-radius:10px;font-weight:600;
font-size:13px;margin-left:8px}
.ok{background:#d4f5dc;color:#176f2c}.bad{background:#fde0e3;color:#b00020}
img{max-width:100%;border:1px solid #eee;margin:6px 0}
#viewer{width:100%;height:520px;border:1px solid #ccc;background:#fff;cursor:grab;
display:block}
pre{background:#f6f6f6;padding:8px;font-size:12px;overflow:auto}
.legend span{display:inline-block;margin-right:14px;font-size:12px}
.legend i{display:inline-block;width:14px;height:3px;vertical-align:middle;margin-right:4px}
"""

_VIEWER_JS = r"""
(function(){
const data = JSON.parse(document.getElementById('viewer-data').textContent);
const cv = document.getElementById('viewer'); const ctx = cv.getContext('2d');
const slider = document.getElementById('time'); const tlabel = document.getElementById('tlabel');
let az = -0.9, el = 0.45, zoom = 1.0, tcur = data.t_end;
slider.max = 1000; slider.value = 1000;
function size(){ const r = cv.getBoundingClientRect(); cv.width = Math.max(300, r.width);
  cv.height = Math.max(200, r.height); }
// bounding box and centre
let lo = [Infinity,Infinity,Infinity], hi = [-Infinity,-Infinity,-Infinity];
function grow(p){ for (let i=0;i<3;i++){ if (p[i]<lo[i]) lo[i]=p[i]; if (p[i]>hi[i]) hi[i]=p[i]; } }
data.curve.forEach(grow); data.traces.forEach(tr => tr.points.forEach(grow));
(data.spheres||[]).forEach(s => { grow([s.c[0]-s.r,s.c[1]-s.r,s.c[2]-s.r]);
  grow([s.c[0]+s.r,s.c[1]+s.r,s.c[2]+s.r]); });
const ctr = [0,1,2].map(i => 0.5*(lo[i]+hi[i]));
const span = Math.max(1e-6, ...[0,1,2].map(i => hi[i]-lo[i]));
function project(p){
  const x = (p[0]-ctr[0])/span, y = (p[1]-ctr[1])/span, z = (p[2]-ctr[2])/span;
  const ca = Math.cos(az), sa = Math.sin(az), ce = Math.cos(el), se = Math.sin(el);
  const x1 = ca*x - sa*y, y1 = sa*x + ca*y;          // rotate about z
  const y2 = ce*y1 - se*z, z2 = se*y1 + ce*z;        // tilt
  const d = 2.6, f = zoom*Math.min(cv.width, cv.height)*2.0;
  const s = f/(d + y2);
  return [cv.width/2 + s*x1, cv.height/2 - s*z2];
}
function poly(pts, color, width, dash){
  if (pts.length < 2) return; ctx.beginPath(); ctx.strokeStyle = color; ctx.lineWidth = width;
  ctx.setLineDash(dash||[]); let q = project(pts[0]); ctx.moveTo(q[0], q[1]);
  for (let i=1;i<pts.length;i++){ q = project(pts[i]); ctx.lineTo(q[0], q[1]); }
  ctx.stroke(); ctx.setLineDash([]);
}
function dot(p, color, r){ const q = project(p); ctx.beginPath(); ctx.fillStyle = color;
  ctx.arc(q[0], q[1], r, 0, 2*Math.PI); ctx.fill(); }
function curveAt(t){
  if (!data.curve_at || !data.curve_at.length) return data.curve;
  let best = data.curve_at[0];
  for (const c of data.curve_at) if (Math.abs(c.t - t) < Math.abs(best.t - t)) best = c;
  return best.points;
}
function draw(){
  size(); ctx.fillStyle = '#fff'; ctx.fillRect(0,0,cv.width,cv.height);
  // ground grid at the lowest z
  for (let k=0;k<=10;k++){
    const a = lo[0]+(hi[0]-lo[0])*k/10, b = lo[1]+(hi[1]-lo[1])*k/10;
    poly([[a,lo[1],lo[2]],[a,hi[1],lo[2]]], '#eee', 1);
    poly([[lo[0],b,lo[2]],[hi[0],b,lo[2]]], '#eee', 1);
  }
  // axes
  const o = [lo[0],lo[1],lo[2]], L = 0.15*span;
  poly([o,[o[0]+L,o[1],o[2]]], '#d33', 2); poly([o,[o[0],o[1]+L,o[2]]], '#3a3', 2);
  poly([o,[o[0],o[1],o[2]+L]], '#33d', 2);
  (data.spheres||[]).forEach(s => {
    const c = project(s.c), e = project([s.c[0]+s.r, s.c[1], s.c[2]]);
    const rr = Math.hypot(e[0]-c[0], e[1]-c[1]);
    ctx.beginPath(); ctx.fillStyle = 'rgba(255,140,0,0.45)';
    ctx.arc(c[0], c[1], Math.max(2, rr), 0, 2*Math.PI); ctx.fill();
  });
  (data.gates||[]).forEach(gt => poly(gt, '#000', 2.5));
  poly(curveAt(tcur), '#000', 1.6);
  data.traces.forEach(tr => {
    let n = 0; while (n < tr.t.length && tr.t[n] <= tcur + 1e-9) n++;
    const pts = tr.points.slice(0, Math.max(n, 1));
    poly(pts, tr.color, 1.6, tr.dash ? [6,4] : []);
    if (pts.length) dot(pts[pts.length-1], tr.color, 4);
  });
  tlabel.textContent = 't = ' + tcur.toFixed(2) + ' s';
}
let drag = null;
cv.addEventListener('mousedown', e => {
  drag = [e.clientX, e.clientY]; cv.style.cursor = 'grabbing'; });
window.addEventListener('mouseup', () => { drag = null; cv.style.cursor = 'grab'; });
window.addEventListener('mousemove', e => {
  if (!drag) return;
  az -= (e.clientX - drag[0])*0.01;
  el = Math.max(-1.5, Math.min(1.5, el + (e.clientY - drag[1])*0.01));
  drag = [e.clientX, e.clientY]; draw(); });
cv.addEventListener('wheel', e => {
  e.preventDefault(); zoom *= Math.exp(-e.deltaY*0.001); draw(); }, {passive: false});
slider.addEventListener('input', () => { tcur = data.t_end * slider.value / 1000; draw(); });
window.addEventListener('resize', draw);
draw();
document.body.setAttribute('data-viewer', 'ready');
})();
"""

_PALETTE = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
            "#17becf"]


def _thin(a: np.ndarray, t: np.ndarray) -> tuple[list[list[float]], list[float]]:
    ok = np.all(np.isfinite(a), axis=-1)
    a, t = a[ok], t[ok]
    step = max(1, math.ceil(len(a) / MAX_POINTS))
    idx = np.r_[np.arange(0, len(a), step), len(a) - 1] if len(a) else np.arange(0)
    idx = np.unique(idx)
    pts = a[idx]
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    return np.round(pts[:, :3], 5).tolist(), np.round(t[idx], 4).tolist()


def _pad3(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.shape[1] == 2:
        return np.column_stack([a, np.zeros(len(a))])
    return a[:, :3]


def viewer_data(outcome: Any) -> dict[str, Any]:
    """The curve, trajectories, obstacles and gates for the 3D view (plain lists).

    Parameters
    ----------
    outcome : Outcome
        The run outcome.

    Returns
    -------
    dict
        JSON-ready data.
    """
    g = outcome.geometry
    lab0 = outcome.runs[0].label
    tool_mode = g.dim > 3
    traces = outcome.traces[:12]
    out: dict[str, Any] = {"traces": [], "t_end": float(max(tr.t[-1] for tr in traces))}
    if tool_mode and g.circle is not None:
        c, r, n = g.circle
        u = np.cross([0.0, 0.0, 1.0], n)
        u = u / np.linalg.norm(u)
        a = np.linspace(0, 2 * np.pi, 200)
        ring = c + r * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * np.array([0, 0, 1.0]))
        out["curve"] = np.round(ring, 5).tolist()
    else:
        out["curve"] = np.round(_pad3(g.curves[lab0]), 5).tolist()
    table = g.curve_at.get(lab0)
    if table:
        keys = sorted(table)
        step = max(1, len(keys) // 60)
        out["curve_at"] = [{"t": float(k), "points": np.round(_pad3(table[k]), 4).tolist()}
                           for k in keys[::step]]
    runs = list(dict.fromkeys(tr.run for tr in traces))
    for i, tr in enumerate(traces):
        pts = tr.extras.get("tool") if tool_mode else tr.position
        if pts is None:
            continue
        color = _PALETTE[(runs.index(tr.run) if len(runs) > 1 else i) % len(_PALETTE)]
        p, t = _thin(np.asarray(pts), tr.t)
        out["traces"].append({"label": tr.label, "color": color, "points": p, "t": t,
                              "dash": tr.role == "baseline"})
    spheres = []
    for ob in g.obstacles.get(lab0, []) if not tool_mode else []:
        if ob["kind"] == "sphere":
            c = list(ob["center"]) + ([0.0] if len(ob["center"]) == 2 else [])
            spheres.append({"c": c, "r": ob["radius"]})
    out["spheres"] = spheres
    gates = []
    for gt in g.gates:
        c = np.asarray(gt["center"])
        side = np.array([-math.sin(gt["yaw"]), math.cos(gt["yaw"]), 0.0]) * gt["width"] / 2
        up = np.array([0.0, 0.0, gt["height"] / 2])
        gates.append(np.round([c - side - up, c + side - up, c + side + up, c - side + up,
                               c - side - up], 4).tolist())
    out["gates"] = gates
    return out


def _fmt(v: Any) -> str:
    if v is None:
        return "&ndash;"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return html.escape(", ".join(str(x) for x in v)) or "&ndash;"
    return html.escape(str(v))


_TOP_KEYS = ("distance_final", "distance_max", "distance_max_after_convergence",
             "distance_bound", "converged", "time_to_converge", "speed_error_rms",
             "speed_error_max_after_convergence", "obstacle_clearance_min", "v_m",
             "feedforward_max", "wall_time", "compile_time")
#: Metrics shown only where they have a value (RotorPy scenarios, ``convergence.transient``).
_TRANSIENT_KEYS = ("distance_rms_after_transient", "distance_max_after_transient", "finite")


def write_report(outcome: Any, folder: str | Path, *, figures: Sequence[Path] = (),
                 animation: Path | None = None) -> Path:
    """Write ``report.html`` into a run folder.

    Parameters
    ----------
    outcome : Outcome
        The run outcome.
    folder : str or Path
        The run folder (the figures are referenced by file name).
    figures : sequence of Path
        PNG files of the figures, in order.
    animation : Path, optional
        The GIF.

    Returns
    -------
    Path
        The report file.
    """
    from ..scenarios.schema import FIGURE_KINDS

    folder = Path(folder)
    m = outcome.metrics
    scn = outcome.scenario
    ok = m["status"] == "ok"
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>vfnav: {html.escape(scn.name)}</title><style>{_CSS}</style></head><body>",
             f"<header><h1>{html.escape(scn.title)}<span class='badge {'ok' if ok else 'bad'}'>"
             f"{html.escape(m['status'])}</span></h1><p>scenario <b>{html.escape(scn.name)}</b>"
             f" &middot; thesis {html.escape(scn.thesis)} &middot; {scn.time.duration:g} s "
             f"simulated in {m.get('wall_time', 0):.1f} s"
             + (f" (+ {m['compile_time']:.1f} s compiling numba kernels, a first run only)"
                if m.get("compile_time", 0) >= 0.05 else "") + "</p></header><main>"]
    if scn.description:
        parts.append(f"<section><p>{html.escape(scn.description)}</p></section>")
    if m.get("rotorpy"):
        rp = m["rotorpy"]
        parts.append("<section><h2>RotorPy</h2><p style='font-size:12px'>Flown on RotorPy "
                     f"{html.escape(str(rp.get('rotorpy', '')))}: vfnav's controller in "
                     "<code>cmd_ctbr</code> (run <b>vector-field</b>, solid) and RotorPy's "
                     "SE3Control on the time-parametrized curve (run <b>se3</b>, dashed), "
                     "same vehicle, wind and start.</p><table>"
                     + "".join(f"<tr><td>{html.escape(str(k))}</td><td>{_fmt(v)}</td></tr>"
                               for k, v in rp.items()) + "</table></section>")
    # viewer
    data = json.dumps(viewer_data(outcome), separators=(",", ":"))
    legend = "".join(f"<span><i style='background:{tr['color']}'></i>"
                     f"{html.escape(tr['label'])}</span>"
                     for tr in viewer_data(outcome)["traces"])
    what = "tool path and target circle" if outcome.geometry.dim > 3 else \
        "curve (black) and trajectories"
    parts.append("<section><h2>Interactive 3D view</h2><p style='font-size:12px'>" + what
                 + ". Drag to rotate, scroll to zoom, slide to move in time.</p>"
                 "<canvas id='viewer'></canvas><div><input id='time' type='range' min='0' "
                 "max='1000' style='width:60%'> <span id='tlabel'></span></div>"
                 f"<div class='legend'>{legend}</div>"
                 f"<script type='application/json' id='viewer-data'>{data}</script>"
                 f"<script>{_VIEWER_JS}</script></section>")
    # checks
    rows = []
    for name, c in m["checks"].items():
        if c["passed"] is None:
            cls, word = "skip", "skipped"
        else:
            cls, word = ("pass", "passed") if c["passed"] else ("fail", "FAILED")
        extra = c.get("skipped") or c.get("reason") or c.get("note") or ""
        rows.append(f"<tr><td>{html.escape(name)}</td><td>{_fmt(c['value'])} {c['op']} "
                    f"{_fmt(c['limit'])}</td><td class='{cls}'>{word}</td>"
                    f"<td>{html.escape(extra)}</td></tr>")
    parts.append("<section><h2>Checks (the claim of the thesis section)</h2><table><tr>"
                 "<th>check</th><th>value vs limit</th><th>result</th><th>note</th></tr>"
                 + "".join(rows) + "</table>"
                 + ("".join(f"<p class='fail'>{html.escape(w)}</p>" for w in m.get("why", [])))
                 + "</section>")
    # metrics
    from ..scenarios.metrics import METRICS

    top_keys = list(_TOP_KEYS) + [k for k in _TRANSIENT_KEYS if m.get(k) is not None]
    mrows = "".join(
        f"<tr><td>{k}</td><td>{_fmt(m.get(k))}</td><td>{html.escape(METRICS[k].unit)}</td>"
        f"<td>{html.escape(METRICS[k].meaning)}: <code>{html.escape(METRICS[k].formula)}"
        "</code></td></tr>" for k in top_keys)
    parts.append("<section><h2>Metrics</h2><p style='font-size:12px'>D is the distance to "
                 "the curve's closest point, Phi the field, v the executed velocity, t_c the "
                 "time to converge. Per run: the worst over its starts; overall: the worst "
                 "over the path-following runs.</p><table><tr><th>metric</th><th>value</th>"
                 "<th>unit</th><th>definition</th></tr>" + mrows + "</table>")
    run_keys = [k for k in ("distance_final", "distance_max_after_convergence",
                            *_TRANSIENT_KEYS,
                            "time_to_converge", "converged", "speed_error_rms",
                            "obstacle_clearance_min", "speed_max", "branch_switches",
                            "singular_clearance_min", "dv_meets_d_time", "gate_miss_max",
                            "contour_directions")
                if any(r.get(k) is not None for r in m["runs"].values())]
    head = "".join(f"<th>{k}</th>" for k in run_keys)
    body = "".join(f"<tr><td>{html.escape(lab)} ({html.escape(r.get('role', ''))})</td>"
                   + "".join(f"<td>{_fmt(r.get(k))}</td>" for k in run_keys) + "</tr>"
                   for lab, r in m["runs"].items())
    parts.append(f"<h2>Per run</h2><table><tr><th>run</th>{head}</tr>{body}</table></section>")
    # figures
    figs = []
    for f in figures:
        kind = Path(f).stem
        figs.append(f"<h3 style='font-size:14px'>{html.escape(FIGURE_KINDS.get(kind, kind))}"
                    f"</h3><img src='{html.escape(Path(f).name)}' alt='{html.escape(kind)}'>")
    if animation is not None:
        figs.append(f"<h3 style='font-size:14px'>animation</h3>"
                    f"<img src='{html.escape(Path(animation).name)}' alt='animation'>")
    parts.append("<section><h2>Figures</h2>" + "".join(figs) + "</section>")
    parts.append("<section><h2>Files</h2><p>metrics.json, scenario.yaml (the scenario as "
                 "run), timeseries.npz:</p><pre>" + html.escape(TIMESERIES_LAYOUT)
                 + "</pre></section>")
    import yaml

    text = yaml.safe_dump(scn.model_dump(mode="json", exclude_none=True), sort_keys=False)
    parts.append("<section><details><summary>Scenario as run</summary><pre>"
                 + html.escape(text) + "</pre></details></section>")
    parts.append("</main></body></html>")
    path = folder / "report.html"
    path.write_text("".join(parts), "utf-8")
    return path
