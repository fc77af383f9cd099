"""The MCAP log of a run (vfnav.adapters.mcap), ``vfnav run``'s run.mcap and ``vfnav export``.

Oracles: the run folder's own ``timeseries.npz`` (what the log must hold, step by step), the
``mcap`` reader library (container, indexes, CRCs) and ``mcap-ros2-support``'s CDR decoder,
written independently of the encoder in vfnav.
"""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mcap")
pytest.importorskip("mcap_ros2")
pytest.importorskip("yaml")

from mcap.exceptions import McapError  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.stream_reader import CRCValidationError  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from vfnav import scenarios  # noqa: E402
from vfnav.adapters import mcap as vm  # noqa: E402
from vfnav.cli import main  # noqa: E402

#: A quick scenario with obstacles (one appears at t = 1 s) and a ground robot with a heading.
SCENARIO = "skidsteer-cones"
DURATION = 3.0


def _read(path: Path) -> dict:
    """Every message of a log, decoded, by topic: (log_time, publish_time, schema, message)."""
    by_topic: dict[str, list] = defaultdict(list)
    with open(path, "rb") as fh:
        r = make_reader(fh, decoder_factories=[DecoderFactory()], validate_crcs=True)
        for schema, channel, msg, dec in r.iter_decoded_messages(log_time_order=True):
            by_topic[channel.topic].append((msg.log_time, msg.publish_time, schema.name, dec))
        fh.seek(0)
        r = make_reader(fh)
        attachments = {a.name: a for a in r.iter_attachments()}
        metadata = {m.name: m.metadata for m in r.iter_metadata()}
        header = r.get_header()
    return {"topics": by_topic, "attachments": attachments, "metadata": metadata,
            "header": header}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("mcap") / "cones"
    scenarios.run_scenario(scenarios.load(SCENARIO), out, duration=DURATION, animation=False)
    return out


@pytest.fixture(scope="module")
def log(run_dir) -> dict:
    return _read(run_dir / "run.mcap")


def test_every_array_of_the_time_series_is_a_signal_to_the_step(run_dir, log):
    traces = vm.read_timeseries(run_dir)
    assert list(traces) == ["main"]
    arrays = traces["main"]
    t_ns = np.round(arrays["t"] * 1e9).astype(np.int64)
    fields = json.loads(log["metadata"]["vfnav"]["fields"])
    keys = [k for k in arrays if k != "t"]
    assert {"x", "u", "u_command", "D", "D_o", "signals/D", "signals/s"} <= set(keys)
    for topic in ("state", "signals"):
        msgs = log["topics"][f"/main/{topic}"]
        assert len(msgs) == len(t_ns), topic
        assert np.array_equal([m[0] for m in msgs], t_ns), topic
        assert np.array_equal([m[1] for m in msgs], t_ns), topic
        assert {m[2] for m in msgs} == {"vfnav_msgs/msg/Signals" if topic == "state"
                                        else "vfnav_msgs/msg/Signals2"}
    for key in keys:
        topic, name = ("signals", key[8:]) if key.startswith("signals/") else ("state", key)
        field = fields[f"main/{topic}"][name]
        assert field == field.lower()   # ROS 2 field names
        got = np.array([np.atleast_1d(getattr(m[3], field))
                        for m in log["topics"][f"/main/{topic}"]])
        # float64 values travel as their 8 bytes and come back exact; 1e-9 is the bar
        np.testing.assert_allclose(got, arrays[key].reshape(len(t_ns), -1), rtol=0,
                                   atol=1e-9, equal_nan=True, err_msg=key)
    assert fields["main/state"]["D"] == "d" and fields["main/signals"]["Phi_T_norm"] == \
        "phi_t_norm"


def test_pose_and_transform_follow_the_robot(run_dir, log):
    arrays = vm.read_timeseries(run_dir)["main"]
    t_ns = np.round(arrays["t"] * 1e9).astype(np.int64)
    tf, pose = log["topics"]["/main/tf"], log["topics"]["/main/pose"]
    assert len(tf) == len(pose) == len(t_ns)
    assert np.array_equal([m[0] for m in tf], t_ns)
    tr = [m[3].transforms[0] for m in tf]
    assert {x.header.frame_id for x in tr} == {"world"}
    assert {x.child_frame_id for x in tr} == {"main/robot"}
    stamps = [x.header.stamp.sec * 10**9 + x.header.stamp.nanosec for x in tr]
    assert np.array_equal(stamps, t_ns)
    xyz = np.array([[x.transform.translation.x, x.transform.translation.y,
                     x.transform.translation.z] for x in tr])
    x = arrays["x"]   # skid-steer state [x, y, yaw]: the body origin in the plane, z = 0
    np.testing.assert_allclose(xyz, np.column_stack([x[:, :2], np.zeros(len(x))]),
                               rtol=0, atol=1e-9)  # copied floats: exact up to the stated bar
    q = np.array([[m[3].pose.orientation.z, m[3].pose.orientation.w] for m in pose])
    yaw = 2 * np.arctan2(q[:, 0], q[:, 1])
    # yaw -> quaternion -> yaw in float64: a few ulps of angles of order 1
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw - x[:, 2]))), 0, atol=1e-12)


def test_scene_curve_obstacles_trail_field(run_dir, log):
    topics = log["topics"]
    (curve,) = topics["/main/curve"]
    strip = curve[3].markers[1]
    assert strip.type == 4 and len(strip.points) == vm.CURVE_POINTS   # a line strip
    obstacles = topics["/main/obstacles"]
    # the first cone appears at 1 s, the second at 20 s (after the 3 s run): sets at 0 and 1 s
    assert [m[0] for m in obstacles] == [0, 10**9]
    assert [len(m[3].markers) for m in obstacles] == [1, 2]   # DELETEALL first, then the set
    cone = obstacles[1][3].markers[1]
    assert cone.type == 3 and cone.scale.x == pytest.approx(0.3)  # 2D disc of radius 0.15
    trail = topics["/main/trail"]
    assert len(trail) == int(DURATION * vm.TRAIL_RATE) + 1
    assert len(trail[-1][3].poses) == len(vm.read_timeseries(run_dir)["main"]["t"])
    field = topics["/main/field"]
    assert len(field) == int(DURATION * vm.FIELD_RATE) + 1
    arrows = field[0][3].markers[1:]
    assert len(arrows) == vm.FIELD_SIDE[2] ** 2 and all(a.type == 0 for a in arrows)


def test_the_file_says_what_ran(run_dir, log):
    assert log["header"].profile == "ros2"
    att = log["attachments"]
    assert att["scenario.yaml"].data.decode() == (run_dir / "scenario.yaml").read_text()
    assert json.loads(att["metrics.json"].data) == json.loads(
        (run_dir / "metrics.json").read_text())
    meta = log["metadata"]["vfnav"]
    assert meta["scenario"] == SCENARIO
    assert json.loads(meta["traces"]) == {"main": "/main"}


def test_runs_and_starts_get_their_own_namespaces(tmp_path):
    out = tmp_path / "tref"
    scenarios.run_scenario(scenarios.load("trefoil-augmented"), out, duration=0.5,
                           animation=False)
    topics = _read(out / "run.mcap")["topics"]
    for ns in ("/sv_closest", "/sv_elsewhere"):
        assert f"{ns}/curve" in topics and f"{ns}/tf" in topics
        assert f"{ns}/signals" in topics and f"{ns}/state" in topics
    assert vm.topic_namespace("vector-field#2") == "/vector_field/start2"
    assert vm.topic_namespace("3d") == "/_3d"


def test_no_mcap_skips_the_log(tmp_path):
    out = tmp_path / "plain"
    scenarios.run_scenario(scenarios.load(SCENARIO), out, duration=0.5, animation=False,
                           mcap=False)
    assert (out / "metrics.json").is_file() and not (out / "run.mcap").exists()


def test_truncated_and_corrupted_files_are_detected(run_dir, tmp_path):
    data = (run_dir / "run.mcap").read_bytes()
    with pytest.raises(McapError):   # cut in the middle: the reader finds no valid footer
        list(make_reader(io.BytesIO(data[: len(data) // 2])).iter_messages())
    # an uncompressed log with one byte flipped inside a chunk: the chunk's CRC catches it
    path = tmp_path / "plain.mcap"
    with vm.McapLog(path, compression="none") as lg:
        lg.add_signals("/a", np.arange(50) * 0.1, {"D": np.linspace(0, 1, 50)})
    raw = bytearray(path.read_bytes())
    ci = make_reader(io.BytesIO(bytes(raw))).get_summary().chunk_indexes[0]
    raw[ci.chunk_start_offset + ci.chunk_length - 40] ^= 0xFF
    with pytest.raises(CRCValidationError):
        list(make_reader(io.BytesIO(bytes(raw)), validate_crcs=True).iter_messages())


def test_a_failed_write_leaves_no_log(run_dir, tmp_path, monkeypatch):
    folder = tmp_path / "copy"
    folder.mkdir()
    for name in ("timeseries.npz", "scenario.yaml", "metrics.json"):
        (folder / name).write_bytes((run_dir / name).read_bytes())

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(vm.McapLog, "add_attachment", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        vm.write_run_log(folder)
    assert sorted(p.name for p in folder.iterdir()) == ["metrics.json", "scenario.yaml",
                                                         "timeseries.npz"]


def test_live_use_one_step_at_a_time(tmp_path):
    path = tmp_path / "live.mcap"
    with vm.McapLog(path) as lg:
        for k in range(5):   # a robot logging as it goes, steps out of order within a flush
            t = 0.1 * (4 - k)
            lg.add_poses("/robot", t, [t, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0])
            lg.add_signals("/robot", t, {"beta": 2 * t, "rates": [t, 0.0, -t]})
        lg.add_obstacles("/robot", 0.0, [{"kind": "cylinder", "center": [1, 2, 0],
                                          "radius": 0.5, "height": 2.0}])
    topics = _read(path)["topics"]
    times = [m[0] for m in topics["/robot/signals"]]
    assert times == sorted(times) and len(times) == 5
    assert [m[3].rates[2] for m in topics["/robot/signals"]] == pytest.approx(
        [-1e-9 * t for t in times], abs=1e-9)   # log times are t rounded to 1 ns
    assert [m[3].beta for m in topics["/robot/signals"]] == pytest.approx(
        [2e-9 * t for t in times], abs=2e-9)   # log times are t rounded to 1 ns; beta = 2 t
    lg = vm.McapLog(tmp_path / "z.mcap")
    lg.add_signals("/r", 0.0, {"beta": 1.0})
    with pytest.raises(ValueError, match="names and shapes"):
        lg.add_signals("/r", 0.1, {"beta": 1.0, "D": 2.0})
    lg.abort()
    with pytest.raises(TypeError, match="kind"):
        vm.McapLog(tmp_path / "x.mcap").add_obstacles("/r", 0.0, [{"kind": "cone"}])
    with pytest.raises(ValueError, match="position"):
        vm.McapLog(tmp_path / "y.mcap").add_poses("/r", [0.0, 0.1], np.zeros((3, 3)))


def test_layout_is_an_importable_layout_for_the_run_topics(log):
    lay = json.loads(vm.LAYOUT_FILE.read_text())
    panels = set(lay["configById"])
    leaves, stack = [], [lay["layout"]]
    while stack:
        node = stack.pop()
        if isinstance(node, str):
            leaves.append(node)
        else:
            stack += [node["first"], node["second"]]
    assert set(leaves) == panels
    assert any(p.startswith("3D!") for p in panels) and any(p.startswith("Plot!") for p in
                                                           panels)
    three_d = next(v for k, v in lay["configById"].items() if k.startswith("3D!"))
    assert set(three_d["topics"]) <= set(log["topics"])
    plotted = {p["value"].split(".")[0] for k, v in lay["configById"].items()
               if k.startswith("Plot!") for p in v["paths"]}
    assert {"/main/state"} <= plotted & set(log["topics"])
    state = log["topics"]["/main/state"][0][3]
    for v in lay["configById"].values():   # the plotted fields of /main/state exist
        for path in v.get("paths", []):
            if path["value"].startswith("/main/state."):
                assert hasattr(state, path["value"].split(".")[1].split("[")[0]), path
    assert vm.layout("/other")["configById"]["3D!vfnav3d"]["followTf"] == "other/robot"


def _cli(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLCONFIGDIR=os.environ.get("MPLCONFIGDIR", "/tmp"))
    return subprocess.run([sys.executable, "-m", "vfnav.cli", *args], capture_output=True,
                          text=True, env=env, timeout=300)


def test_export_mcap_matches_the_run_log(run_dir, log, tmp_path):
    out = tmp_path / "exported.mcap"
    res = _cli("export", str(run_dir), "--format", "mcap", "--out", str(out))
    assert res.returncode == 0, res.stderr
    got = _read(out)
    assert set(got["topics"]) == set(log["topics"])
    for topic, msgs in log["topics"].items():
        assert [m[:3] for m in got["topics"][topic]] == [m[:3] for m in msgs], topic
    assert set(got["attachments"]) == {"scenario.yaml", "metrics.json"}


def test_export_csv_holds_the_time_series(run_dir, tmp_path):
    out = tmp_path / "ts.csv"
    res = _cli("export", str(run_dir), "--format", "csv", "--out", str(out))
    assert res.returncode == 0, res.stderr
    arrays = vm.read_timeseries(run_dir)["main"]
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(arrays["t"])
    assert {r["trace"] for r in rows} == {"main"}
    # repr() of a float64 round-trips exactly; the stated bar is 1e-9
    np.testing.assert_allclose([float(r["t"]) for r in rows], arrays["t"], rtol=0, atol=1e-9)
    np.testing.assert_allclose([float(r["x[2]"]) for r in rows], arrays["x"][:, 2], rtol=0,
                               atol=1e-9)
    np.testing.assert_allclose([float(r["signals/D"]) for r in rows], arrays["signals/D"],
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("case", ["missing", "not_a_run", "format", "unwritable"])
def test_export_bad_input_is_one_line_and_exit_2(case, run_dir, tmp_path, capsys):
    args = {"missing": [str(tmp_path / "nope"), "--format", "mcap"],
            "not_a_run": [str(tmp_path), "--format", "csv"],
            "format": [str(run_dir), "--format", "xls"],
            "unwritable": [str(run_dir), "--format", "csv", "--out",
                           str(tmp_path / "no" / "such" / "x.csv")]}[case]
    assert main(["export", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vfnav: error: ")


@pytest.mark.parametrize("frame", ["w", "wo", "wor", "worl", "world_frame"])
def test_packed_layouts_decode_for_every_string_alignment(frame, tmp_path, monkeypatch):
    """Poses and paths are packed for many steps at once; the frame names move the float64
    block across the 8-byte alignment, and the independent decoder must read every case."""
    monkeypatch.setattr(vm, "WORLD_FRAME", frame)
    P = np.arange(12.0).reshape(4, 3)
    with vm.McapLog(tmp_path / "a.mcap") as lg:
        lg.add_path("/x", 0.5, P)
        lg.add_poses("/x", [0.1, 0.2], P[:2], child_frame="c" * len(frame))
    topics = _read(tmp_path / "a.mcap")["topics"]
    (path,) = topics["/x/trail"]
    got = [[q.pose.position.x, q.pose.position.y, q.pose.position.z] for q in path[3].poses]
    assert got == P.tolist() and {q.header.frame_id for q in path[3].poses} == {frame}
    tf = [m[3].transforms[0] for m in topics["/x/tf"]]
    assert [[x.transform.translation.x, x.transform.translation.y, x.transform.translation.z]
            for x in tf] == P[:2].tolist()
    assert [x.header.stamp.nanosec for x in tf] == [100_000_000, 200_000_000]
