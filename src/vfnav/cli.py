"""The ``vfnav`` command line: argument parsing only; the work is done by the library.

Exit codes: 0 success, 1 a run that diverged or failed its checks (``metrics.json`` says
why), 2 bad input (one line on stderr naming the argument or key, no traceback), 3 an internal
error (one line on stderr; the traceback is written to a file that the line names).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import traceback
from collections.abc import Sequence
from pathlib import Path

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT",
           "EXIT_INTERNAL"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3

_MAIN_EPILOG = """\
examples:
  vfnav run                          run the default scenario (quad-knot) into runs/quad-knot
  vfnav run quad-eight --duration 30 a built-in scenario, shortened to 30 s
  vfnav run my.yaml --out runs/mine  your own scenario file
  vfnav list                         the built-in scenarios, one line each
  vfnav show quad-knot > my.yaml     a scenario's YAML, to copy and edit
  vfnav field skidsteer-lemniscate   plot the vector field of a scenario's curve
  vfnav run rotorpy-knot             fly RotorPy's hummingbird (pip install "vfnav[rotorpy]")
  vfnav export runs/quad-knot --format csv   a run's time series as one CSV table
  vfnav ros quad-knot                drive a robot through ROS 1 topics (docs/ros.md)
  vfnav sweep quad-eight --seeds 200 --duration 40   a campaign: 200 disturbed runs

exit codes: 0 success, 1 a run diverged or failed its checks, 2 bad input,
            3 internal error (the message names the file with the details)
"""

_RUN_EPILOG = """\
examples:
  vfnav run
  vfnav run quad-saddle --duration 40 --out runs/saddle-short
  vfnav run path/to/scenario.yaml --no-animation
  vfnav run quad-eight --set field.gain.k_f=3 --set 'initial.position=[-8, -16, 5]'

The run folder gets metrics.json (with the checks of the thesis section), timeseries.npz,
the figures as PNG, animation.gif, report.html (open it in a browser; it works offline) and
run.mcap (open it in Foxglove or Lichtblick; --no-mcap skips it).
Before simulating, vfnav checks that the folder can be written. The run is written to a
hidden staging folder and moved into place at the end, so a run that fails with an error
leaves no folder that looks complete; if writing fails at the end, the simulated data are
kept in a temporary folder that the message names.
exit codes: 0 all checks passed, 1 a run diverged or a check failed, 2 bad input
"""

_FIELD_EPILOG = """\
examples:
  vfnav field ellipse-singular               2D: arrows, streamlines, singular set (green)
  vfnav field quad-knot --out knot-field.png 3D: arrows sampled around the curve
  vfnav field integrator-letters --run letter-g
"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``vfnav``.

    Returns
    -------
    argparse.ArgumentParser
        Parser with the sub-commands ``run``, ``list``, ``show``, ``field``, ``export``,
        ``new``, ``sweep`` and ``ros``.
    """
    fmt = argparse.RawDescriptionHelpFormatter
    p = argparse.ArgumentParser(
        prog="vfnav", formatter_class=fmt, epilog=_MAIN_EPILOG,
        description="Vector-field guidance (Rezende 2022): run the thesis' experiments as "
                    "scenarios, with figures, metrics and an HTML report.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"vfnav {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    r = sub.add_parser("run", help="run a scenario and write its run folder",
                       formatter_class=fmt, epilog=_RUN_EPILOG,
                       description="Run a scenario (a built-in name or a YAML file) and write "
                                   "its run folder.")
    r.add_argument("scenario", nargs="?", default=None, metavar="SCENARIO|FILE",
                   help="built-in scenario name (see `vfnav list`) or a YAML file; default: "
                        "the quickstart scenario quad-knot")
    r.add_argument("--out", metavar="DIR", default=None,
                   help="run folder (default: runs/<scenario name>, runs/ created if "
                        "missing); its parent folder must exist. A folder that vfnav wrote "
                        "gets that run's files replaced (other files are kept); another "
                        "non-empty folder is refused")
    r.add_argument("--force", action="store_true",
                   help="write into a non-empty folder that vfnav did not write: files of "
                        "the same names are replaced (and listed), nothing else is deleted")
    r.add_argument("--duration", metavar="SECONDS", type=_positive_float, default=None,
                   help="override the scenario's duration, s")
    r.add_argument("--check-shortened", action="store_true",
                   help="with a --duration shorter than the scenario's, still evaluate the "
                        "checks that need the whole run (skipped by default)")
    r.add_argument("--no-animation", action="store_true", help="skip the GIF (faster)")
    r.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    r.add_argument("--no-mcap", action="store_true",
                   help="skip run.mcap, the MCAP log for Foxglove, Lichtblick and Rerun")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="sets",
                   type=_key_value,
                   help="replace one value of the scenario: a key path (field.gain.k_f, "
                        "disturbances[0].seed) and a YAML value (3, true, [1, 2, 3], "
                        "{type: constant, ...}); repeatable (a campaign run's replay line)")

    w = sub.add_parser("sweep", help="run a campaign: a scenario over parameters and seeds",
                       formatter_class=fmt, epilog=_SWEEP_EPILOG,
                       description="Run a scenario many times over parameter values, random "
                                   "draws and seeds (a grid times the seeds), on a process "
                                   "pool or a Ray cluster, into one result table with a "
                                   "summary and figures.")
    w.add_argument("scenario", metavar="SCENARIO|FILE",
                   help="built-in scenario name or a YAML file (its `sweep:` section, if any, "
                        "is the campaign; the options below add to it)")
    w.add_argument("--set", action="append", default=[], metavar="KEY=VALUES", dest="sets",
                   type=_key_value,
                   help="swept values of a key: lo:hi:n (linspace), a,b,c (list) or one YAML "
                        "value; repeatable, the grid is the product")
    w.add_argument("--draw", action="append", default=[], metavar="KEY=DIST", dest="draws",
                   type=_key_value,
                   help="a random value per run: box(lo,hi) (uniform per coordinate), "
                        "normal(mu,sigma), choice(a,b,...), randint(lo,hi); repeatable")
    w.add_argument("--seeds", type=_whole(1), default=None, metavar="N",
                   help="runs per grid point (seeds SEED, SEED+1, ...; default 1, or the "
                        "scenario's sweep.seeds)")
    w.add_argument("--seed", type=_whole(0), default=None, metavar="SEED",
                   help="first seed (default 0)")
    w.add_argument("--shapes", default=None, metavar="LIST", type=_shapes,
                   help="disturbance shapes drawn per run within each item's bound: some of "
                        "random, sphere, away, constant, sinusoid (comma-separated)")
    w.add_argument("--duration", metavar="SECONDS", type=_positive_float, default=None,
                   help="override the scenario's duration, s")
    w.add_argument("--out", metavar="DIR", default=None,
                   help="campaign folder (default sweeps/<scenario name>); started again with "
                        "the same options, it skips the runs already done")
    w.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="local: a process pool here (default); ray: a Ray cluster (pip "
                        "install \"vfnav[ray]\")")
    w.add_argument("--workers", type=_whole(1), default=None, metavar="N",
                   help="worker processes (local) or CPUs of the Ray cluster vfnav starts "
                        "(default: this machine's CPUs); 1 runs in this process")
    w.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="a running Ray cluster (ray start --head ...); default: start a "
                        "local one on 127.0.0.1 and stop it at the end")
    w.add_argument("--quiet", action="store_true", help="no progress bar, no summary")

    sub.add_parser("list", help="list the built-in scenarios", formatter_class=fmt,
                   description="The built-in scenarios, one line each: name, thesis section "
                               "and title.", epilog="example:\n  vfnav list\n")

    s = sub.add_parser("show", help="print a scenario's YAML", formatter_class=fmt,
                       description="Print the YAML of a built-in scenario (or a file), to copy "
                                   "and edit.",
                       epilog="examples:\n  vfnav show quad-knot\n"
                              "  vfnav show quad-knot > my.yaml && vfnav run my.yaml\n")
    s.add_argument("scenario", metavar="NAME|FILE")

    f = sub.add_parser("field", help="plot the vector field of a scenario's curve",
                       formatter_class=fmt, epilog=_FIELD_EPILOG,
                       description="Plot the field of a scenario's curve: arrows and "
                                   "streamlines with the singular set in green (2D), sampled "
                                   "arrows (3D).")
    f.add_argument("scenario", metavar="NAME|FILE")
    f.add_argument("--out", metavar="PNG|DIR", default=None,
                   help="image file, or an existing folder to write <scenario name>-field.png "
                        "into (default: <scenario name>-field.png here)")
    f.add_argument("--run", metavar="LABEL", default=None,
                   help="which run's curve and field (scenarios with several runs)")
    f.add_argument("--dpi", type=_whole(*DPI_RANGE), default=110,
                   help=f"resolution of the image, dots per inch ({DPI_RANGE[0]} to "
                        f"{DPI_RANGE[1]})")
    e = sub.add_parser("export", help="convert a run folder's time series to MCAP or CSV",
                       formatter_class=fmt, epilog=_EXPORT_EPILOG,
                       description="Convert a run folder's time series (timeseries.npz, with "
                                   "metrics.json and scenario.yaml when present) to an MCAP "
                                   "log or a CSV table.")
    e.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by `vfnav run`")
    e.add_argument("--format", required=True, metavar="mcap|csv",
                   help="mcap: the ROS 2 log `vfnav run` writes as run.mcap; csv: one table, "
                        "a row per trace and step")
    e.add_argument("--out", metavar="PATH", default=None,
                   help="output file (default: RUN_DIR/run.mcap or RUN_DIR/timeseries.csv)")
    n = sub.add_parser("new", help="write a commented scenario template that runs",
                       formatter_class=fmt, epilog=_NEW_EPILOG,
                       description="Write a scenario file to start from: a robot, a curve "
                                   "(formulas, points or a curve of the thesis), the field, "
                                   "the controller, checks and figures, each commented.")
    n.add_argument("name", metavar="NAME", help="the scenario's name (also the file's)")
    n.add_argument("--robot", default="single_integrator", metavar="TYPE",
                   help="single_integrator (default), unicycle, skid_steer or quadcopter")
    n.add_argument("--curve", default="expression", metavar="KIND",
                   help="expression (formulas in s, default), points or named")
    n.add_argument("--out", metavar="FILE", default=None, help="the file (default NAME.yaml)")
    n.add_argument("--force", action="store_true", help="replace an existing file")
    _add_ros_parser(sub, fmt)
    return p


_NEW_EPILOG = """\
examples:
  vfnav new my-drone --robot quadcopter --curve expression && vfnav run my-drone.yaml
  vfnav new lab-loop --robot skid_steer --curve points --out scenarios/lab-loop.yaml
exit codes: 0 written, 2 bad input (or the file exists: --force replaces it)
"""


_SWEEP_EPILOG = """\
examples:
  vfnav sweep quad-eight --seeds 200 --duration 40
  vfnav sweep quad-knot --set field.gain.k_f=0.5:3:6 --set controller.k_v=1,2,4 --seeds 5
  vfnav sweep quad-espcopter --shapes random,sphere,away,sinusoid --seeds 50
  vfnav sweep ellipse-singular --draw initial.position='box(-3,3)' --seeds 100
  vfnav sweep quad-eight --seeds 200 --engine ray --address 10.0.0.5:6379

The campaign folder gets results.parquet (one row per run: parameters, seed, every metric,
checks, status and the `vfnav run ... --set ...` line that replays the run alone; pandas:
pd.read_parquet), parts/ (a file per finished run: an interrupted campaign started again
skips them), runs/<run_id>.yaml (each run's scenario), summary.md and figures.
exit codes: 0 done, 1 some run raised an error (see its `why`), 2 bad input
"""


def _key_value(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), value


def _whole(lo: int, hi: int | None = None):
    """An argparse type: a whole number in ``[lo, hi]`` (no upper limit when ``hi`` is None)."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
        if hi is not None and not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be from {lo} to {hi}, got {v}")
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {v}")
        return v

    return parse


def _shapes(text: str) -> list[str]:
    from .scenarios.sweep import SHAPES

    out = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in out if s not in SHAPES]
    if bad or not out:
        raise argparse.ArgumentTypeError(f"expected some of {', '.join(SHAPES)}, got {text!r}")
    return out


#: Resolutions ``vfnav field --dpi`` accepts (above it, a 7x6 inch image passes 100 Mpixel).
DPI_RANGE = (20, 1200)


_EXPORT_EPILOG = """\
examples:
  vfnav export runs/quad-knot --format mcap --out knot.mcap
  vfnav export runs/quad-knot --format csv

The Foxglove / Lichtblick layout (3D view, plots of D and the commands, for the topics of a
run called main) is the package file vfnav/adapters/data/vfnav-layout.json.
exit codes: 0 written, 2 bad input
"""


_ROS_EPILOG = """\
examples:
  vfnav ros quad-knot                            odometry on drone/odom, commands on drone/acrorate
  vfnav ros skidsteer-lemniscate --odom /odom --cmd-vel /cmd_vel
  vfnav ros quad-espcopter --state-input pose --pose /mocap/espcopter/pose
  vfnav ros my.yaml __ns:=/robot1                ROS remappings are passed through
  vfnav ros ellipse-singular --record lab.mcap  record the run for Foxglove, Lichtblick, Rerun

Curves can be replaced at run time on `path` (nav_msgs/Path), `example_path`
(distancefield/Path) and `example_path_equation` (distancefield/PathEq). Options left out are read
from the node's private parameters (~odom_timeout, ~topics/odom ...). rospy comes from Debian
(docs/ros.md). exit codes: 0 stopped normally, 2 bad input
"""


def _add_ros_parser(sub: argparse._SubParsersAction, fmt: type) -> None:
    r = sub.add_parser("ros", help="run the ROS 1 node that drives a robot along a scenario's "
                                   "curve", formatter_class=fmt, epilog=_ROS_EPILOG,
                       description="Run a ROS 1 node whose curve, field, robot, controller and "
                                   "rate come from a scenario (as `vfnav run`), closing the "
                                   "loop through topics.")
    r.add_argument("scenario", metavar="SCENARIO|FILE", help="built-in scenario or YAML file")
    r.add_argument("--run", metavar="LABEL", default=None, help="which run of the scenario")
    r.add_argument("--state-input", choices=("odometry", "pose"), default=None,
                   help="nav_msgs/Odometry (default) or geometry_msgs/PoseStamped from motion "
                        "capture (velocity estimated by the node)")
    for name, what in (("odom", "nav_msgs/Odometry in"), ("pose", "PoseStamped in"),
                       ("cmd-vel", "Twist out"), ("wheels", "skid-steer wheel speeds out"),
                       ("acrorate", "quadcopter thrust + body rates out (Quaternion)"),
                       ("attitude-target", "mavros_msgs/AttitudeTarget out ('' disables)"),
                       ("path", "nav_msgs/Path in"), ("df-path", "distancefield/Path in"),
                       ("df-path-equation", "distancefield/PathEq in"),
                       ("diagnostics", "prefix of the diagnostics topics"),
                       ("world-frame", "frame_id of the diagnostics"),
                       ("body-frame", "frame_id of AttitudeTarget")):
        r.add_argument(f"--{name}", metavar="NAME", default=None, help=f"topic/frame: {what}")
    r.add_argument("--odom-timeout", metavar="SECONDS", type=_positive_float, default=None,
                   help="publish the stop output when the last state is older (default: 5 "
                        "control periods, at least 0.1 s)")
    r.add_argument("--filter-time-constant", metavar="SECONDS", type=float, default=None,
                   help="low-pass time constant of the velocity estimated from poses "
                        "(default 0.02)")
    r.add_argument("--thrust-full", metavar="NEWTONS", type=_positive_float, default=None,
                   help="thrust that AttitudeTarget.thrust = 1 stands for")
    r.add_argument("--duration", metavar="SECONDS", type=_positive_float, default=None,
                   help="stop after this long (wall time); default: until shut down")
    r.add_argument("--summary", metavar="JSON", default=None,
                   help="write latency and counters to this file at exit")
    r.add_argument("--record", metavar="FILE.mcap", default=None,
                   help="record every control cycle (pose, command, D, closest point, field, "
                        "mode, latency), the curve, the scenario and the summary to an MCAP "
                        "file with the topics of `vfnav run`'s run.mcap; renamed into place "
                        "when the node stops, discarded if it fails (needs vfnav[mcap])")
    r.add_argument("--name", default="vfnav", help="ROS node name (default vfnav)")


def _cmd_ros(args: argparse.Namespace, remaps: list[str]) -> int:
    from . import scenarios

    try:
        scn = scenarios.load(args.scenario)
    except scenarios.ScenarioError as exc:
        return _error(str(exc))
    from .adapters import ros as ros_adapter
    from .adapters.ros_env import RosUnavailableError

    names = {"odom": args.odom, "pose": args.pose, "cmd_vel": args.cmd_vel,
             "wheels": args.wheels, "acrorate": args.acrorate,
             "attitude_target": args.attitude_target, "path": args.path,
             "df_path": args.df_path, "df_path_equation": args.df_path_equation,
             "diagnostics": args.diagnostics, "world_frame": args.world_frame,
             "body_frame": args.body_frame}
    try:
        ros_adapter.run_node(scn, run=args.run,
                             topics={k: v for k, v in names.items() if v is not None},
                             state_input=args.state_input, odom_timeout=args.odom_timeout,
                             filter_time_constant=args.filter_time_constant,
                             thrust_full=args.thrust_full, duration=args.duration,
                             summary=args.summary, record=args.record,
                             node_name=args.name, argv=remaps)
    except RosUnavailableError as exc:
        return _error(str(exc))
    except ValueError as exc:
        return _error(str(exc))
    except ImportError as exc:   # --record without the mcap library
        from .adapters.mcap import MCAP_EXTRA

        return _error(f"--record needs the mcap library ({exc}); {MCAP_EXTRA}")
    return EXIT_OK


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not v > 0 or v != v or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return v


def _error(msg: str) -> int:
    print(f"vfnav: error: {msg}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _internal_error(exc: BaseException) -> int:
    """Write the traceback to a file in the temporary folder and say where, in one line."""
    fd, path = tempfile.mkstemp(prefix=f"vfnav-crash-{time.strftime('%Y%m%d-%H%M%S')}-",
                                suffix=".txt")
    with open(fd, "w", encoding="utf-8") as f:
        f.write(f"vfnav {' '.join(sys.argv[1:])}\n\n")
        traceback.print_exception(exc, file=f)
    print(f"vfnav: internal error ({type(exc).__name__}: {exc}); this is a bug in vfnav, "
          f"details in {path}", file=sys.stderr)
    return EXIT_INTERNAL


def _cmd_list() -> int:
    from . import scenarios

    rows = []
    for name in scenarios.names():
        scn = scenarios.load(name)
        rows.append((name, scn.thesis, scn.title))
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    for name, thesis, title in rows:
        print(f"{name:<{w0}}  {thesis:<{w1}}  {title}")
    return EXIT_OK


def _cmd_show(source: str) -> int:
    from . import scenarios
    from .scenarios.loader import resolve_source

    try:
        text, _ = resolve_source(source)
    except scenarios.ScenarioError as exc:
        return _error(str(exc))
    sys.stdout.write(text if text.endswith("\n") else text + "\n")
    return EXIT_OK


def _summary(outcome: object, out: Path) -> None:
    m = outcome.metrics  # type: ignore[attr-defined]
    compiled = m.get("compile_time") or 0.0
    extra = (f", + {compiled:.1f} s compiling numba kernels (cached for later runs)"
             if compiled >= 0.05 else "")
    # a run that stopped early (at the end of its open curve, blocked) simulated less
    t_end = m.get("time_end")
    simulated = m["duration"] if t_end is None else min(float(t_end), float(m["duration"]))
    span = (f"{simulated:g} s" if simulated >= m["duration"]
            else f"{simulated:g} of {m['duration']:g} s")
    print(f"scenario {m['scenario']}: {m['status']}  ({span} simulated in "
          f"{m['wall_time']:.1f} s{extra})")
    for key in ("distance_final", "distance_max_after_convergence", "distance_bound",
                "time_to_converge", "speed_error_rms", "obstacle_clearance_min",
                "distance_rms_after_transient", "distance_max_after_transient"):
        v = m.get(key)
        if v is not None:
            print(f"  {key:32s} {v:.4g}" if isinstance(v, float) else f"  {key:32s} {v}")
    for name, c in m["checks"].items():
        word = "skipped" if c["passed"] is None else ("ok" if c["passed"] else "FAILED")
        val = c["value"]
        val = f"{val:.4g}" if isinstance(val, float) else val
        lim = c["limit"]
        lim = f"{lim:.4g}" if isinstance(lim, float) else lim
        print(f"  check {name:40s} {word:7s} {val} {c['op']} {lim}")
    for w in m.get("why", []):
        print(f"  why: {w}")
    print(f"report: {out / 'report.html'}")


def _cmd_run(args: argparse.Namespace) -> int:
    from . import scenarios

    source = args.scenario or scenarios.DEFAULT_SCENARIO
    try:
        if args.sets:
            from .scenarios import sweep

            data, label = sweep.load_mapping(source)
            over = [(k, sweep.parse_single(k, v)) for k, v in args.sets]
            scn = scenarios.parse(sweep.apply_overrides(data, over), label)
        else:
            scn = scenarios.load(source)
    except scenarios.ScenarioError as exc:
        return _error(str(exc))
    out = Path(args.out) if args.out else Path("runs") / scn.name
    try:
        folder = scenarios.RunFolder(out, force=args.force, create_parents=args.out is None)
        outcome = scenarios.run_scenario(scn, folder, duration=args.duration,
                                         progress=not args.quiet,
                                         animation=False if args.no_animation else None,
                                         mcap=not args.no_mcap,
                                         check_shortened=args.check_shortened,
                                         compile_ahead=True)
    except (scenarios.ScenarioError, scenarios.RunFolderError) as exc:
        return _error(str(exc))
    if folder.replaced:
        print(f"vfnav: --force: replaced {', '.join(folder.replaced)} in {out}",
              file=sys.stderr)
    if not args.quiet:
        _summary(outcome, out)
    return EXIT_OK if outcome.passed else EXIT_FAILED


def _cmd_new(args: argparse.Namespace) -> int:
    from . import scenarios
    from .scenarios import template as T

    if args.robot not in T.ROBOTS:
        return _error(f"--robot: expected one of {', '.join(T.ROBOTS)}, got {args.robot!r}")
    if args.curve not in T.CURVES:
        return _error(f"--curve: expected one of {', '.join(T.CURVES)}, got {args.curve!r}")
    out = Path(args.out) if args.out else Path(f"{args.name}.yaml")
    if out.exists() and not args.force:
        return _error(f"--out: {out} exists (--force replaces it)")
    if not out.parent.is_dir():
        return _error(f"--out: no such folder {out.parent}")
    try:
        text = T.template(args.name, args.robot, args.curve, file=str(out))
    except scenarios.ScenarioError as exc:
        return _error(str(exc))
    try:
        out.write_text(text, "utf-8")
    except OSError as exc:
        return _error(f"--out: cannot write {out} ({exc.strerror or exc})")
    print(f"wrote {out}: run it with `vfnav run {out}`")
    return EXIT_OK
def _cmd_sweep(args: argparse.Namespace) -> int:
    import importlib.util

    from . import scenarios
    from .scenarios import sweep

    if importlib.util.find_spec("pyarrow") is None:
        return _error('vfnav sweep writes Parquet and needs pyarrow: pip install "vfnav[cli]"')
    if args.engine == "ray" and importlib.util.find_spec("ray") is None:
        return _error('--engine ray needs Ray: pip install "vfnav[ray]"')
    try:
        data, label = sweep.load_mapping(args.scenario)
        spec = sweep.SweepSpec.build(args.sets, args.draws, seeds=args.seeds, seed=args.seed,
                                     shapes=args.shapes, section=data.get("sweep"))
        tasks = sweep.plan(data, spec, source=args.scenario, duration=args.duration)
        out = Path(args.out) if args.out else Path("sweeps") / str(data["name"])
        if not args.quiet:
            print(f"sweep {label}: {len(tasks)} runs into {out} ({args.engine} engine)",
                  file=sys.stderr)
        res = sweep.run_sweep(data, spec, out, source=args.scenario, duration=args.duration,
                              engine=args.engine, workers=args.workers, address=args.address,
                              progress=not args.quiet, tasks=tasks)
    except scenarios.ScenarioError as exc:
        return _error(str(exc))
    if not args.quiet:
        print(res.summary)
        print(f"results: {out / 'results.parquet'}  ({len(res.executed)} run now, "
              f"{res.skipped} done before)")
    return EXIT_FAILED if res.errors else EXIT_OK


def _cmd_export(args: argparse.Namespace) -> int:
    import importlib.util

    from .adapters import mcap as vm

    if args.format not in ("mcap", "csv"):
        return _error(f"--format: expected mcap or csv, got {args.format!r}")
    if args.format == "mcap" and importlib.util.find_spec("mcap") is None:
        return _error(f"--format mcap needs the mcap package: {vm.MCAP_EXTRA}")
    out = Path(args.out) if args.out else None
    if out is not None and (out.is_dir() or not out.parent.is_dir()
                            or not os.access(out.parent, os.W_OK)):
        why = "is a folder" if out.is_dir() else "no such folder" if not out.parent.is_dir() \
            else "folder is not writable"
        return _error(f"--out {out}: {why}")
    try:
        write = vm.write_run_log if args.format == "mcap" else vm.write_run_csv
        path = write(args.run_dir, out)
    except ValueError as exc:
        return _error(str(exc))
    except OSError as exc:
        where = f"--out {out}" if out is not None else f"RUN_DIR {args.run_dir}"
        return _error(f"{where}: cannot write the {args.format} file ({exc.strerror or exc})")
    print(f"{args.format}: {path}")
    return EXIT_OK


def _cmd_field(args: argparse.Namespace) -> int:
    import os

    from . import scenarios

    try:
        scn = scenarios.load(args.scenario)
    except scenarios.ScenarioError as exc:
        return _error(str(exc))
    out = Path(args.out) if args.out else Path(f"{scn.name}-field.png")
    if out.is_dir():
        out = out / f"{scn.name}-field.png"
    if out.suffix.lower() != ".png":
        return _error(f"--out: expected a .png file or an existing folder, got {args.out!r}")
    if not out.parent.is_dir():
        return _error(f"--out: no such folder {out.parent}")
    try:  # a file in the destination folder, before any work (replaced by the image)
        fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".png", dir=out.parent)
        os.close(fd)
    except OSError as exc:
        return _error(f"--out: cannot write in {out.parent} ({exc.strerror or exc})")
    try:
        from .scenarios.figures import field_figure

        data = scenarios.field_data(scn, run=args.run)
        field_figure(data).savefig(tmp, dpi=args.dpi, format="png")
        os.replace(tmp, out)
    except scenarios.ScenarioError as exc:
        return _error(str(exc))
    except OSError as exc:
        return _error(f"--out: cannot write {out} ({exc.strerror or exc})")
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    print(f"field of {scn.name}: {out}")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``vfnav`` command line.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0 success, 1 a run diverged or failed its checks, 2 bad input,
        3 an internal error.
    """
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    remaps = [a for a in argv if ":=" in a]   # ROS remappings (name:=value, __ns:=...)
    argv = [a for a in argv if ":=" not in a]
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 0 for --help/--version, 2 for bad arguments
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help()
        return EXIT_OK
    try:
        if args.command == "list":
            return _cmd_list()
        if args.command == "show":
            return _cmd_show(args.scenario)
        if args.command == "field":
            return _cmd_field(args)
        if args.command == "export":
            return _cmd_export(args)
        if args.command == "new":
            return _cmd_new(args)
        if args.command == "ros":
            return _cmd_ros(args, remaps)
        if args.command == "sweep":
            return _cmd_sweep(args)
        return _cmd_run(args)
    except KeyboardInterrupt:
        print("vfnav: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # anything unexpected is a bug: one line, details in a file
        return _internal_error(exc)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
