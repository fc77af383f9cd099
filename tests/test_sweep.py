"""Campaigns (vfnav sweep): key paths, draws, engines, resume, replay, bad input."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vfnav import cli, scenarios
from vfnav.scenarios import sweep
from vfnav.scenarios.sweep_report import wilson_interval

pytest.importorskip("pyarrow")

SRC = str(Path(__file__).resolve().parents[1] / "src")

#: A single integrator on an ellipse with a bounded random velocity disturbance: a run takes
#: milliseconds once the kernels are loaded, so a campaign's time is its workers' start-up.
TINY = """\
name: tiny
curve: {type: named, name: ellipse, params: {a: 2.0, b: 1.2}}
robot: {type: single_integrator, dim: 2}
field: {speed: 1.0, gain: {type: atan, k_f: 1.0}}
controller: {type: velocity}
disturbances:
  - {type: random_bounded, input: velocity, bound: 0.2, hold: 0.1, seed: 0}
initial: {position: [3.0, 0.5]}
time: {duration: 2.0, control_rate: 50, substeps: 1}
bound: {type: velocity_tube, delta_v: 0.2}
convergence: {distance: bound, settle: 0.2}
checks:
  - {metric: distance_max_after_convergence, max: distance_bound}
outputs: {animation: false}
"""

ARGS = ["--set", "field.gain.k_f=0.5:2:2", "--draw", "initial.position=box(-3,3)",
        "--seeds", "2"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("scn") / "tiny.yaml"
    p.write_text(TINY)
    return p


@pytest.fixture(scope="module")
def local_run(tiny: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("local") / "camp"
    assert cli.main(["sweep", str(tiny), *ARGS, "--out", str(out), "--workers", "2",
                     "--quiet"]) == 0
    return out


# ------------------------------------------------------------------------ parsing
def test_values_ranges_lists_and_flow_values() -> None:
    assert sweep.parse_values("k", "1:5:3") == [1.0, 3.0, 5.0]
    assert sweep.parse_values("k", "0.5,1,2") == [0.5, 1, 2]
    assert sweep.parse_values("k", "[1.0, 2.0]") == [[1.0, 2.0]]
    assert sweep.parse_values("k", "1e-3") == [0.001]          # YAML 1.2 float
    with pytest.raises(scenarios.ScenarioError, match="lo:hi:n"):
        sweep.parse_values("k", "1:5")
    assert sweep.parse_key("runs[1].field.gain.k_f") == ("runs", 1, "field", "gain", "k_f")


def test_wilson_interval_known_values() -> None:
    # Reference values of the Wilson score interval (z = 1.96), to the 4 digits printed in
    # Brown, Cai and DasGupta (2001); tolerance 5e-5 is the rounding of those digits.
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=5e-5)
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=5e-5)


def test_shapes_stay_within_the_bound(tiny: Path) -> None:
    data, label = sweep.load_mapping(str(tiny))
    spec = sweep.SweepSpec.build(seeds=40, shapes=list(sweep.SHAPES))
    tasks = sweep.plan(data, spec, source=label)
    kinds = set()
    for t in tasks:
        item = t.data["disturbances"][0]
        kinds.add((item["type"], item.get("on_sphere", False)))
        if item["type"] in ("random_bounded", "away_from_curve"):
            assert item["bound"] == 0.2
        else:   # the norm of a constant vector or a sinusoid's amplitude is the bound
            vec = item.get("vector", item.get("amplitude"))
            # 1e-12: rounding of a unit vector scaled by the bound
            assert np.linalg.norm(vec) == pytest.approx(0.2, abs=1e-12)
    assert len(kinds) == 5                        # every shape drawn in 40 runs
    again = sweep.plan(data, spec, source=label)  # the same seeds give the same runs
    assert [t.run_id for t in again] == [t.run_id for t in tasks]


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize(("args", "key"), [
    (["--set", "field.gain.kq=1"], "field.gain.kq"),
    (["--set", "field.speed=-1"], "field.speed"),
    (["--set", "disturbances[3].bound=1"], "disturbances[3]"),
    (["--draw", "initial.position=box(3,1)"], "initial.position"),
    (["--set", "field..speed=1"], "--set"),
])
def test_bad_keys_and_values_exit_2_before_work(tiny: Path, tmp_path: Path, capsys,
                                                args: list[str], key: str) -> None:
    out = tmp_path / "camp"
    assert cli.main(["sweep", str(tiny), *args, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err
    assert not out.exists()                       # refused before any work


def test_run_set_refuses_an_unknown_key(tiny: Path, tmp_path: Path, capsys) -> None:
    assert cli.main(["run", str(tiny), "--set", "controller.k_q=1", "--out",
                     str(tmp_path / "r"), "--quiet"]) == 2
    assert "controller.k_q" in capsys.readouterr().err


# -------------------------------------------------------------------------- engines
@pytest.mark.slow
def test_ray_engine_gives_the_same_result_file(local_run: Path, tiny: Path, tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("ray")
    import ray

    # The local cluster vfnav starts (on 127.0.0.1, stopped at the end): its workers import
    # vfnav from this checkout through PYTHONPATH, which they inherit.
    monkeypatch.setenv("PYTHONPATH", SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    out = tmp_path / "camp"
    assert cli.main(["sweep", str(tiny), *ARGS, "--out", str(out), "--engine", "ray",
                     "--workers", "2", "--quiet"]) == 0
    assert not ray.is_initialized()               # the cluster is stopped
    a = (local_run / "results.parquet").read_bytes()
    b = (out / "results.parquet").read_bytes()
    assert a == b                                 # the same bytes: same rows, same order
    import pandas as pd

    assert len(pd.read_parquet(out / "results.parquet")) == 4


@pytest.mark.parametrize(("address", "loopback"), [
    (None, True), ("127.0.0.1:6379", True), ("localhost:6379", True),
    ("ray://127.0.0.1:10001", True), ("[::1]:6379", True), ("10.0.0.5:6379", False),
    ("head.example:6379", False)])
def test_ray_stays_on_loopback_for_a_cluster_on_this_machine(address, loopback) -> None:
    assert sweep._loopback_host(address) is loopback


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_ray_engine_on_an_external_cluster(local_run: Path, tiny: Path) -> None:
    # A Ray head node started here as its own processes (`ray start --head --block`, a new
    # session so that its raylet, GCS and workers share its process group), bound to
    # 127.0.0.1 on a free port with its own temporary folder; the real `vfnav sweep` command
    # joins it with --address. Stopped by that process group only (never `ray stop`, which
    # stops every Ray process on the machine). RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 keeps the
    # head on the loopback interface (without it Ray advertises the machine's address and
    # listens on all interfaces; see sweep._engine_ray).
    pytest.importorskip("ray")
    import tempfile

    ray_cli = Path(sys.executable).with_name("ray")
    assert ray_cli.is_file(), f"the ray command is missing beside {sys.executable}"
    # short: Ray's socket paths under it must stay below the 107 characters of AF_UNIX
    tmp = Path(tempfile.mkdtemp(prefix="vfray", dir="/tmp"))
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": SRC, "RAY_USAGE_STATS_ENABLED": "0",
           "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
    head_log = open(tmp / "head.log", "w")
    head = subprocess.Popen(
        [str(ray_cli), "start", "--head", "--block", "--node-ip-address", "127.0.0.1",
         "--port", str(port), "--num-cpus", "1", "--include-dashboard", "false",
         "--disable-usage-stats", "--object-store-memory", str(100 * 2**20),
         "--temp-dir", str(tmp / "ray")],
        env=env, stdout=head_log, stderr=subprocess.STDOUT, start_new_session=True)
    out = tmp / "camp"
    try:
        deadline = time.monotonic() + 180      # the head takes seconds, minutes when loaded
        while "Ray runtime started" not in (tmp / "head.log").read_text():
            assert head.poll() is None and time.monotonic() < deadline, \
                (tmp / "head.log").read_text()[-3000:]
            time.sleep(0.5)
        argv = [sys.executable, "-m", "vfnav.cli", "sweep", str(tiny), *ARGS, "--out",
                str(out), "--engine", "ray", "--address", f"127.0.0.1:{port}", "--quiet"]
        # the command itself, not this test, keeps its driver on the loopback interface
        sweep_env = {k: v for k, v in env.items() if k != "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"}
        proc = subprocess.run(argv, env=sweep_env, capture_output=True, text=True, timeout=600)
        assert head.poll() is None, (tmp / "head.log").read_text()[-3000:]
        assert proc.returncode == 0, proc.stderr[-3000:]
        # the same bytes as the local engine's file for the same seeds: same rows, same order
        assert (out / "results.parquet").read_bytes() == \
            (local_run / "results.parquet").read_bytes()
    finally:
        if head.poll() is None:
            os.killpg(head.pid, signal.SIGTERM)
            try:
                head.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(head.pid, signal.SIGKILL)
                head.wait(10)
        head_log.close()
        # whatever of the head's group outlived it (a worker that ignored SIGTERM)
        try:
            os.killpg(head.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        shutil.rmtree(tmp, ignore_errors=True)


def test_resume_after_a_killed_campaign_runs_only_what_is_left(tiny: Path,
                                                               tmp_path: Path) -> None:
    out = tmp_path / "camp"
    n = 8
    argv = [sys.executable, "-m", "vfnav.cli", "sweep", str(tiny), "--seeds", str(n),
            "--duration", "30", "--workers", "1", "--out", str(out), "--quiet"]
    env = {**os.environ, "PYTHONPATH": SRC}
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list((out / "parts").glob("*.parquet"))) >= 2:
                break
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    before = {p.stem for p in (out / "parts").glob("*.parquet")}
    assert 2 <= len(before) < n, "the campaign ended before it could be interrupted"
    data, label = sweep.load_mapping(str(tiny))
    spec = sweep.SweepSpec.build(seeds=n)
    res = sweep.run_sweep(data, spec, out, source=str(tiny), duration=30.0, workers=1)
    assert res.skipped == len(before)
    assert len(res.executed) == n - len(before)   # nothing run twice
    assert not set(res.executed) & before
    df = sweep.read_results(out)
    assert len(df) == n and df["run_id"].is_unique and list(df["index"]) == list(range(n))


def test_a_campaign_folder_is_not_mixed_with_another(local_run: Path, tiny: Path,
                                                     capsys) -> None:
    assert cli.main(["sweep", str(tiny), "--seeds", "3", "--out", str(local_run),
                     "--quiet"]) == 2
    assert "another campaign" in capsys.readouterr().err


# --------------------------------------------------------------------------- replay
def test_a_replayed_run_equals_its_row(local_run: Path, tmp_path: Path) -> None:
    df = sweep.read_results(local_run)
    row = df.iloc[3]
    argv = shlex.split(row["replay"])
    assert argv[:2] == ["vfnav", "run"]
    out = tmp_path / "replay"
    cli.main(argv[1:] + ["--out", str(out), "--no-animation", "--no-mcap", "--quiet"])
    m = json.loads((out / "metrics.json").read_text())
    # Exact equality: the replay is the same scenario through the same deterministic code.
    for name in ("distance_final", "distance_max", "distance_max_after_convergence",
                 "time_to_converge", "speed_error_rms", "distance_bound"):
        v = row[name]
        assert (m[name] is None and (v is None or np.isnan(v))) or m[name] == v, name
    assert m["status"] == row["status"]
    # The run's own scenario file replays it too.
    scn = scenarios.load(local_run / "runs" / f"{row['run_id']}.yaml")
    again = scenarios.simulate_scenario(scn).metrics
    assert again["distance_final"] == row["distance_final"]


def test_ray_address_where_no_head_listens_is_refused_before_any_run(tiny: Path,
                                                                     tmp_path: Path) -> None:
    # ray.init on such an address neither fails nor returns; the command refuses it at once
    out = tmp_path / "camp"
    argv = [sys.executable, "-m", "vfnav.cli", "sweep", str(tiny), *ARGS, "--out", str(out),
            "--engine", "ray", "--address", f"127.0.0.1:{_free_port()}", "--quiet"]
    proc = subprocess.run(argv, env={**os.environ, "PYTHONPATH": SRC}, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "--address" in proc.stderr and "no Ray head answers" in proc.stderr, proc.stderr
    assert not (out / "parts").exists()


@pytest.mark.parametrize("address", ["nohost", "127.0.0.1:notaport", "127.0.0.1:70000", ":6379"])
def test_ray_address_that_is_not_host_port_is_refused(address: str) -> None:
    with pytest.raises(scenarios.ScenarioError, match="--address"):
        sweep._check_reachable(address)
