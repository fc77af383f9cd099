"""The ROS 1 node (vfnav.adapters.ros) against a real rosmaster on 127.0.0.1.

Each end-to-end test starts three things in their own processes: the node (``vfnav ros``), a
simulated robot (``python -m vfnav.adapters.ros_sim``: vfnav's own model stepped in real time,
publishing odometry or motion-capture poses and applying the commands it receives) and, once per
module, ``rosmaster`` on a free loopback port with ROS_HOME / ROS_LOG_DIR in a temporary folder.
They talk through topics only; the oracle is the robot's true state as the simulator recorded
it, measured against the curve with the library's global closest point. Every process stops by
itself on a timeout and is stopped by pid (SIGTERM, then SIGKILL) in the teardown.

Durations are the few seconds each robot needs to converge (from simulations of the same
scenarios) plus a margin, so that the module runs in about two minutes on a loaded 2-core
machine. The tolerances are the scenarios' own thresholds; what scheduling jitter can change
(message delays, late control cycles) is discussed at each one.

Without rospy these tests FAIL (they never skip): install ROS 1 from Debian, see
``vfnav.adapters.ros_env.ROS_INSTALL_HINT``.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from vfnav import scenarios
from vfnav.adapters import ros as vros
from vfnav.adapters.ros_env import MD5, ROS_INSTALL_HINT, RosUnavailableError, import_rospy
from vfnav.scenarios import registry as R

SRC = Path(__file__).resolve().parents[1] / "src"


# ----------------------------------------------------------------------- ROS-free parts
def test_split_equation_and_u_to_s():
    parts = vros.split_equation("[2*cos(u), max(u, 1)*sin(2*pi*u), 0.0]")
    assert parts == ["2*cos(u)", "max(u, 1)*sin(2*pi*u)", "0.0"]
    for bad in ("2*cos(u), 0, 0", "[1, 2]", "[(1, 2, 3]", "[" + "u+" * 2000 + "u, 0, 0]"):
        with pytest.raises(vros.CurveMessageError):
            vros.split_equation(bad)


def test_path_equation_goes_through_the_grammar():
    c = vros.curve_from_path_equation("[2*cos(2*pi*u), 1.5*sin(2*pi*u), 0.0]", 0.0, 1.0,
                                      True, 2)
    # oracle: the ellipse written out; 1e-12 is rounding of the grammar's numpy path
    s = np.linspace(0.0, 1.0, 7)
    ref = np.stack([2 * np.cos(2 * np.pi * s), 1.5 * np.sin(2 * np.pi * s)], axis=-1)
    assert np.allclose(c.point(s), ref, rtol=0, atol=1e-12)
    hostile = ["[__import__('os').system('touch x'), 0, 0]", "[u.__class__, 0, 0]",
               "[open('/etc/passwd'), 0, 0]", "[eval('1'), 0, 0]", "[lambda: 0, 0, 0]",
               "[u; import os, 0, 0]", "[(1).real, 0, 0]"]
    for eq in hostile:
        with pytest.raises(vros.CurveMessageError):
            vros.curve_from_path_equation(eq, 0.0, 1.0, False, 3)
    with pytest.raises(vros.CurveMessageError):
        vros.curve_from_path_equation("[u, u, u]", 1.0, 0.0, False, 3)   # u_i > u_f


def test_curve_from_points_closed_when_repeated():
    P = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0]], dtype=float)
    assert vros.curve_from_points(P, 2, None).closed
    assert not vros.curve_from_points(P[:3], 2, None).closed
    for bad in (P[:1], np.array([[0, 0, np.nan], [1, 0, 0]]), np.zeros((3, 2))):
        with pytest.raises(vros.CurveMessageError):
            vros.curve_from_points(bad, 2, None)


def test_velocity_estimator_lag():
    # constant acceleration a: the backward difference lags by dt/2, the discrete first-order
    # filter of a ramp by dt e / (1 - e) more (its steady state); after 400 samples (14 time
    # constants) the transient is below 1e-6 of the lag
    T = 0.02
    est = vros.VelocityEstimator(time_constant=T)
    dt, a = 1 / 180, 2.0
    for k in range(400):
        t = k * dt
        v = est.update(t, np.array([0.5 * a * t * t, 0.0, 0.0]))
    lag = (a * t - v[0]) / a
    e = math.exp(-dt / T)
    expected = dt / 2 + dt * e / (1 - e)
    assert lag == pytest.approx(expected, rel=1e-6)
    assert lag == pytest.approx(0.0201, abs=1e-4)       # the 20.1 ms of the docstring


def test_navigator_states_and_stop_outputs():
    quad = vros.Navigator(scenarios.load("quad-espcopter"))
    x = quad.state([0.1, 0.2, 0.02], [0, 0, 0, 1], [0, 0, 0])
    assert x.shape == (15,) and np.allclose(x[6:], np.eye(3).ravel())
    assert quad.stop_command("stale").thrust == 0.0          # never airborne: zero thrust
    quad.state([0.1, 0.2, 0.5], [0, 0, 0, 1], [0, 0, 0])
    stop = quad.stop_command("stale")                        # airborne: hover, zero rates
    assert stop.thrust == pytest.approx(0.0395 * 9.81) and not np.any(stop.body_rates)
    with pytest.raises(ValueError):
        quad.state([np.nan, 0, 0], [0, 0, 0, 1], [0, 0, 0])
    skid = vros.Navigator(scenarios.load("skidsteer-lemniscate"))
    yaw = 0.7
    x = skid.state([1, 2, 0], [0, 0, math.sin(yaw / 2), math.cos(yaw / 2)], [0, 0, 0])
    assert np.allclose(x, [1, 2, yaw], atol=1e-12)
    out = skid.command(0.0, x)
    assert out.twist is not None and np.all(np.isfinite(out.twist[0]))
    with pytest.raises(ValueError, match="drives robots"):
        vros.Navigator(scenarios.load("manipulator-circle"))


#: An open polyline (3.1 m of arc) for the `finished` mode: a single integrator starts 0.3 m
#: beside its first end and stops at the final end (3, 0.5).
OPEN_LINE = """\
name: open-line
curve: {type: points, points: [[0.0, 0.0], [1.0, 0.0], [2.0, 0.5], [3.0, 0.5]], closed: false}
robot: {type: single_integrator, dim: 2}
field: {speed: 1.0, gain: {type: atan, k_f: 1.0}}
controller: {type: velocity}
initial: {position: [0.0, 0.3]}
time: {duration: 8.0, control_rate: 50, substeps: 1}
convergence: {distance: 0.01}
outputs: {animation: false}
"""
OPEN_END = np.array([3.0, 0.5])


def test_navigator_finished_at_the_end_of_an_open_curve(tmp_path):
    # Euler steps of the commands at the node's 50 Hz: the robot follows, slows in the stop
    # ramp (never `blocked` there), and from the first `finished` cycle on gets zero commands
    # (stop output) and stays within the settle tolerance (0.01 m, the scenario's convergence
    # distance) of the end point
    path = tmp_path / "open.yaml"
    path.write_text(OPEN_LINE)
    nav = vros.Navigator(scenarios.load(path))
    assert nav.finish_tolerance == 0.01
    x, dt, modes, speeds = np.array([0.0, 0.3]), 0.02, [], []
    for k in range(400):
        out = nav.command(k * dt, x)
        modes.append(out.mode)
        speeds.append(float(np.linalg.norm(out.twist[0])))
        x = x + dt * out.u
    first = modes.index("finished")
    assert set(modes[:first]) == {"following"} and set(modes[first:]) == {"finished"}
    assert speeds[first - 1] > 0.0 and not any(speeds[first:])
    assert np.linalg.norm(x - OPEN_END) <= 0.01


def _recorded_cycles(path, n, monkeypatch=None):
    """Run `n` cycles of the node's recorder on quad-knot's start state (no ROS)."""
    nav = vros.Navigator(scenarios.load("quad-knot"))
    rec = vros._Recorder(str(path), nav, "test")
    rec.start(0.0)
    x = nav._x_start.copy()
    out = nav.command(0.0, x)
    p = vros._pad3(np.asarray(nav.model.position(x), dtype=np.float64))
    for k in range(n):
        rec.cycle(k * nav.control_dt, k * nav.control_dt, out, x, p, 0.001)
    return rec


def test_recorder_writes_on_its_thread_everything_the_cycles_gave(tmp_path):
    pytest.importorskip("mcap")
    from mcap.reader import make_reader

    path = tmp_path / "r.mcap"
    n = 2 * vros.RECORD_CHUNK + 7           # two batches handed over and a remainder at close
    rec = _recorded_cycles(path, n)
    assert rec._thread is not None and rec._thread.is_alive()
    switch = rec._switch
    rec.close({"ok": True})
    assert rec._thread is None and sys.getswitchinterval() == switch   # restored
    with open(path, "rb") as fh:
        counts = {}
        rd = make_reader(fh)
        for _, ch, _ in rd.iter_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
    by_name = {t.rsplit("/", 1)[1]: c for t, c in counts.items()}
    assert by_name["signals"] == by_name["pose"] == by_name["state"] == n, counts
    # arrows at FIELD_RATE (1 Hz) from the first cycle on: 100 Hz cycles over 1.07 s
    assert by_name["field"] == 2 and by_name["curve"] == 1


def test_recorder_failure_on_its_thread_is_reported_and_leaves_no_file(tmp_path):
    pytest.importorskip("mcap")
    path = tmp_path / "r.mcap"
    rec = _recorded_cycles(path, 3)

    def broken(*args, **kwargs):
        raise OSError("disk full")

    rec.log.add_poses = broken              # the next batch fails on the writer thread
    with pytest.raises(RuntimeError, match="disk full"):
        rec.close({})
    assert not path.exists() and not list(tmp_path.iterdir())


def test_navigator_mode_contouring_near_an_obstacle():
    # quad-obstacles: 5 cm above the first sphere the navigation field contours it (D_o well
    # inside its D_in); far from every obstacle it follows the curve
    s = scenarios.load("quad-obstacles")
    ob = scenarios.expand_runs(s)[0].obstacles[0]
    nav = vros.Navigator(s)
    near = np.array(ob.center) + [0.0, 0.0, ob.radius + 0.05]
    assert nav.command(0.0, nav.state(near, [0, 0, 0, 1], [0, 0, 0])).mode == "contouring"
    assert nav.command(0.1, nav.state([3, 3, 3], [0, 0, 0, 1], [0, 0, 0])).mode == "following"


# --------------------------------------------------------------------------- the master
#: The tests against a real rosmaster need Debian's ROS 1 packages (.ci/run installs them):
#: they are in the `slow` set, which CI runs, so the README's default test command works on a
#: machine without ROS. Without rospy they fail, saying what to install.
needs_ros = pytest.mark.slow


@pytest.fixture(scope="module")
def rospy():
    try:
        return import_rospy()
    except RosUnavailableError as exc:
        pytest.fail(f"rospy is required for the ROS tests: {exc}\nInstall: {ROS_INSTALL_HINT}",
                    pytrace=False)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen, grace: float = 5.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


@pytest.fixture(scope="module")
def master(rospy, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ros")
    port = _free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1",
               ROS_HOME=str(tmp / "home"), ROS_LOG_DIR=str(tmp / "log"),
               PYTHONPATH=os.pathsep.join([str(SRC)] + [p for p in [os.environ.get(
                   "PYTHONPATH")] if p]))
    saved = {k: os.environ.get(k) for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOME",
                                            "ROS_LOG_DIR")}
    os.environ.update({k: env[k] for k in saved})
    log = open(tmp / "master.log", "w")
    proc = subprocess.Popen(["timeout", "900", "rosmaster", "--core", "-p", str(port)],
                            env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        import rosgraph

        deadline = time.monotonic() + 20
        while True:
            try:
                rosgraph.Master("/vfnav_test").getPid()
                break
            except Exception:  # noqa: BLE001 - not up yet
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError("rosmaster did not start; see " + str(tmp)) from None
                time.sleep(0.1)
        rospy.init_node("vfnav_test", anonymous=True, disable_signals=True)
        yield {"env": env, "tmp": tmp}
    finally:
        rospy.signal_shutdown("tests done")
        _stop(proc)
        log.close()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _scenario_file(tmp: Path, name: str, **changes) -> Path:
    data = yaml.safe_load(scenarios.catalogue_text(name))
    for key, value in changes.items():
        sec, _, sub = key.partition("__")
        if sub:
            data.setdefault(sec, {})[sub] = value
        else:
            data[sec] = value
    path = tmp / f"{name}-{len(list(tmp.iterdir()))}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


class Rig:
    """A node and a simulated robot in one namespace; ``records()`` after ``wait()``."""

    def __init__(self, master, name, scenario, *, node_args=(), sim_args=(), duration=6.0):
        self.tmp = master["tmp"] / name
        self.tmp.mkdir()
        self.ns = f"/{name}"
        env = dict(master["env"], ROS_NAMESPACE=self.ns)
        py = sys.executable
        self.summary = self.tmp / "summary.json"
        self.record = self.tmp / "record.npz"
        self.procs = []
        self.logs = [open(self.tmp / "node.log", "w"), open(self.tmp / "sim.log", "w")]
        # the node stops itself 90 s after start at the latest, the simulated robot `duration`
        # s after the first command (its wait for that command is capped at 60 s)
        self.procs.append(subprocess.Popen(
            [py, "-m", "vfnav.cli", "ros", str(scenario), "--duration", "90",
             "--summary", str(self.summary), *node_args],
            env=env, stdout=self.logs[0], stderr=subprocess.STDOUT))
        self.procs.append(subprocess.Popen(
            [py, "-m", "vfnav.adapters.ros_sim", str(scenario), "--duration", str(duration),
             "--wait", "60", "--record", str(self.record), *sim_args],
            env=env, stdout=self.logs[1], stderr=subprocess.STDOUT))
        self.duration = duration

    def topic(self, name):
        return f"{self.ns}/{name}"

    def node_alive(self):
        return self.procs[0].poll() is None

    def wait(self):
        sim = self.procs[1]
        sim.wait(self.duration + 90)
        _stop(self.procs[0])
        return self.results()

    def results(self):
        assert self.record.exists(), (self.tmp / "sim.log").read_text()[-2000:]
        rec = dict(np.load(self.record))
        summary = json.loads(self.summary.read_text()) if self.summary.exists() else None
        return rec, summary

    def close(self):
        for p in reversed(self.procs):
            _stop(p)
        for f in self.logs:
            f.close()


@pytest.fixture
def rig(master, request):
    made = []

    def make(scenario, **kw):
        r = Rig(master, request.node.name.replace("[", "_").replace("]", ""), scenario, **kw)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


def _distance(scenario_path, position):
    curve = R.build_curve(scenarios.load(scenario_path).curve).curve
    return curve.closest(position).distance


#: Longest stall of a control cycle (s) the integrator checks allow for. On a loaded 2-core
#: machine the node's cycle or the delivery of a command was seen up to 0.19 s late; meanwhile
#: the robot keeps its last velocity and leaves a curve of curvature kappa by about
#: kappa v^2 tau^2 / 2 (2.8 cm at kappa = 1.39 1/m, the ellipse's largest, v = 1 m/s,
#: tau = 0.2 s), which the 1 cm threshold of the scenario cannot absorb.
STALL = 0.2


def _integrator_converged(D, t, threshold, kappa, speed=1.0, last=2.0):
    """Converged: the median of D over the last `last` s is below the scenario's threshold,
    and no sample is further than a stall of STALL s can take the robot from it."""
    tail = D[t > t[-1] - last]
    allowance = threshold + 0.5 * kappa * speed ** 2 * STALL ** 2
    return float(np.median(tail)) < threshold and float(np.max(tail)) < allowance, (
        float(np.median(tail)), float(np.max(tail)), allowance)


def _wait_for(rospy, topic, cls, timeout=60.0):
    return rospy.wait_for_message(topic, cls, timeout=timeout)


# ------------------------------------------------------------------------ end to end
@needs_ros
def test_generated_messages_have_the_real_checksums(rospy):
    from vfnav.adapters.ros_env import messages

    m = messages()
    for cls in (m.Odometry, m.Path, m.AttitudeTarget, m.DfPath, m.DfPathEq):
        assert cls._md5sum == MD5[cls._type]


@needs_ros
def test_single_integrator_converges(master, rig):
    # ellipse a = 2, b = 1.2 with the reach gain (3.47); start 0.6 m outside the curve
    scn = _scenario_file(master["tmp"], "ellipse-singular",
                         runs=[{"label": "reach", "field": {"speed": 1.0, "gain": {
                             "type": "reach_quadratic", "delta_0": "reach"}}}])
    r = rig(scn, sim_args=["--start", "2.6", "0.3"], duration=6.0)
    rec, summary = r.wait()
    D = _distance(scn, rec["position"])
    t = rec["t"]
    # the scenario's threshold (0.01 m) over the last 2 s (the simulation of the same scenario
    # gets below it after 3.1 s), with the stall allowance of _integrator_converged
    ok, info = _integrator_converged(D, t, scenarios.load(scn).convergence.distance, 2 / 1.2**2)
    assert ok, info
    assert summary["counts"]["commands"] > 0 and summary["latency"]["median_ms"] > 0


@needs_ros
def test_skid_steer_converges(master, rig):
    scn = _scenario_file(master["tmp"], "skidsteer-lemniscate")
    r = rig(scn, duration=9.0)
    rec, _ = r.wait()
    D = _distance(scn, rec["position"])
    t = rec["t"]
    # threshold 0.05 m of the scenario; simulated, D < 0.05 from 3.2 s and < 0.01 from 4.9 s,
    # so the last 3 s have a factor 5 of margin for jitter of the 20 Hz loop
    assert np.max(D[t > t[-1] - 3.0]) < scenarios.load(scn).convergence.distance


@needs_ros
def test_quadcopter_knot_converges_on_acrorate(master, rig):
    scn = _scenario_file(master["tmp"], "quad-knot")
    r = rig(scn, duration=6.0)
    rec, summary = r.wait()
    D = _distance(scn, rec["position"])
    t = rec["t"]
    # threshold 0.05 m of the scenario; simulated, D < 0.01 from 2 s. Measured here the robot
    # stays near 0.02 m (the 100 Hz command arrives up to one period late); the last 2 s must
    # stay under the threshold
    assert np.max(D[t > t[-1] - 2.0]) < scenarios.load(scn).convergence.distance
    assert len(rec["cmd_t"]) > 0.5 * 100 * 6.0   # commands came at (at least half) the rate


@needs_ros
def test_curve_replaced_by_path_equation(master, rig, rospy):
    from vfnav.adapters.ros_env import messages

    m = messages()
    scn = _scenario_file(master["tmp"], "ellipse-singular",
                         runs=[{"label": "reach", "field": {"speed": 1.0, "gain": {
                             "type": "reach_quadratic", "delta_0": "reach"}}}])
    r = rig(scn, sim_args=["--start", "2.6", "0.3"], duration=9.0)
    pub = rospy.Publisher(r.topic("example_path_equation"), m.DfPathEq, queue_size=1,
                          latch=True)
    _wait_for(rospy, r.topic("vfnav/distance"), m.Float64)     # the node runs
    time.sleep(2.0)
    msg = m.DfPathEq(closed_path_flag=True, u_i=0.0, u_f=2 * math.pi,
                     equation="[1.5*cos(u), 1.5*sin(u), 0.0]")
    pub.publish(msg)
    status = _wait_for(rospy, r.topic("vfnav/curve_status"), m.String, 20)
    assert status.data.startswith("accepted"), status.data
    rec, _ = r.wait()
    pub.unregister()
    t, P = rec["t"], rec["position"]
    D_new = np.abs(np.linalg.norm(P, axis=1) - 1.5)     # oracle: distance to the circle
    # The last 2 s on the new circle (curvature 1/1.5), as in _integrator_converged; the
    # switch happened 2 s after the node started, the robot needs about 2 s to move over.
    # The bound is 3 cm, not the scenario's 1 cm: in real time the command's latency leaves a
    # steady radial offset on the circle (4.9 mm measured on an idle machine, 14.4 mm in one CI
    # run), which the simulated scenario's threshold does not allow for. A robot still on the
    # old ellipse (a = 2, b = 1.2) has a median distance to the circle of at least 0.199 m over
    # any 2 m of it (2 s at 1 m/s; computed on 2e5 points), over six times the bound.
    ok, info = _integrator_converged(D_new, t, 0.03, 1 / 1.5)
    assert ok, info


@needs_ros
def test_hostile_path_equation_is_refused(master, rig, rospy, tmp_path):
    from vfnav.adapters.ros_env import messages

    m = messages()
    scn = _scenario_file(master["tmp"], "ellipse-singular",
                         runs=[{"label": "reach", "field": {"speed": 1.0, "gain": {
                             "type": "reach_quadratic", "delta_0": "reach"}}}])
    r = rig(scn, sim_args=["--start", "2.6", "0.3"], duration=6.0)
    marker = tmp_path / "pwned"
    pub = rospy.Publisher(r.topic("example_path_equation"), m.DfPathEq, queue_size=5,
                          latch=True)
    _wait_for(rospy, r.topic("vfnav/distance"), m.Float64)
    pub.publish(m.DfPathEq(closed_path_flag=False, u_i=0.0, u_f=1.0, equation=(
        f"[__import__('os').system('touch {marker}'), 0, 0]")))
    status = _wait_for(rospy, r.topic("vfnav/curve_status"), m.String, 20)
    assert status.data.startswith("rejected"), status.data
    time.sleep(0.5)
    assert r.node_alive()
    mode = _wait_for(rospy, r.topic("vfnav/mode"), m.String, 10)   # still cycling
    assert mode.data in vros.MODES
    rec, summary = r.wait()
    pub.unregister()
    assert not marker.exists()
    assert summary["counts"]["curves_rejected"] == 1 and summary["counts"]["curves_accepted"] == 0
    D = _distance(scn, rec["position"])                     # kept the scenario's curve
    ok, info = _integrator_converged(D, rec["t"], 0.01, 2 / 1.2**2)
    assert ok, info


@needs_ros
def test_stale_odometry_stops_the_robot(master, rig):
    scn = _scenario_file(master["tmp"], "ellipse-singular",
                         runs=[{"label": "reach", "field": {"speed": 1.0, "gain": {
                             "type": "reach_quadratic", "delta_0": "reach"}}}])
    silent, timeout = 2.0, 0.2
    r = rig(scn, node_args=["--odom-timeout", str(timeout)],
            sim_args=["--start", "2.6", "0.3", "--silent-after", str(silent)], duration=4.0)
    rec, summary = r.wait()
    ct, cu = rec["cmd_t"], rec["cmd_u"]
    speed = np.linalg.norm(cu, axis=1)
    # it was moving (v_r = 1 m/s) before the silence; the first commands may be the node's
    # `waiting` stops (the simulated robot's clock starts with the first command, whatever it
    # is), so the check starts 0.5 s in: states come at 50 Hz from the robot's launch on
    moving = (ct > 0.5) & (ct < silent - 0.1)
    assert moving.sum() > 10 and np.all(speed[moving] > 0.5)
    # within the timeout plus 0.25 s of slack (the last odometry may be up to one 20 ms state
    # period older than `silent`; one 20 ms control period to notice; the rest is the delivery
    # and scheduling delay a loaded 2-core machine may add) every command is a stop
    late = ct > silent + timeout + 0.25
    assert late.sum() > 10 and np.all(speed[late] == 0.0)
    assert summary["modes"].get("stale", 0) > 10


@needs_ros
def test_open_curve_finished_stops_the_robot(master, rig):
    scn = master["tmp"] / "open-line.yaml"
    scn.write_text(OPEN_LINE)
    # 3.1 m at 1 m/s and the stop ramp: `finished` after about 5.4 s of commands (the
    # Navigator test above); the robot runs 9 s
    r = rig(scn, sim_args=["--start", "0.0", "0.3"], duration=9.0)
    rec, summary = r.wait()
    assert summary["modes"].get("finished", 0) > 25, summary["modes"]   # > 0.5 s of it
    assert summary["modes"].get("blocked", 0) == 0
    ct, cu, t, P = rec["cmd_t"], rec["cmd_u"], rec["t"], rec["position"]
    speed = np.linalg.norm(cu, axis=1)
    moving = np.nonzero(speed > 0.0)[0]          # the first commands may be `waiting` stops
    assert len(moving) > 100
    tail = np.arange(moving[-1] + 1, len(ct))      # after the last non-zero command
    assert len(tail) > 25 and np.all(speed[tail] == 0.0)
    # stopped: the simulated robot holds still once the zero commands arrive
    still = t > ct[tail[0]] + 0.05
    assert still.sum() > 10 and np.ptp(P[still], axis=0).max() == 0.0
    # where: within the settle tolerance (0.01 m) of the end point, plus what a late cycle
    # lets the robot roll at the ramp's speed there (below 0.07 m/s for STALL = 0.2 s: 1.4 cm)
    assert np.linalg.norm(P[-1] - OPEN_END) <= 0.01 + 0.07 * STALL


@needs_ros
def test_espcopter_rig_mocap(master, rig):
    # Fig. 5.11: poses at 180 Hz from motion capture, the node estimates the velocity and
    # commands at 90 Hz; the drone takes off from the floor under the scenario's disturbances
    scn = _scenario_file(master["tmp"], "quad-espcopter")
    r = rig(scn, node_args=["--state-input", "pose"],
            sim_args=["--state-output", "pose", "--state-rate", "180"], duration=12.0)
    rec, summary = r.wait()
    s = scenarios.load(scn)
    rc = scenarios.expand_runs(s)[0]
    nav = vros.Navigator(s)
    ctx = {"v_m": 0.0, "gain": nav.field.gain, "speed": rc.field.speed,
           "controller": rc.controller, "mass": rc.robot.mass}
    bound = float(R.BOUNDS[s.bound.type](s.bound, ctx))    # (4.29), as the runner computes it
    assert 0.2 < bound < 0.22                              # the thesis' 0.21 m
    D = _distance(scn, rec["position"])
    t = rec["t"]
    inside = np.nonzero(D < bound)[0]
    assert len(inside), "never reached the tube"
    t_in = t[inside[0]]
    # the scenario's check: D stays inside the bound from `settle` (2 s) after entering it;
    # simulated without ROS the max is 0.03 m, so the bound leaves room for the estimator's
    # 23 ms lag and the jitter of the loop
    assert np.max(D[t > t_in + s.convergence.settle]) <= bound
    assert rec["position"][-1, 2] > 0.3                    # it took off
    assert summary["rate_hz"] == 90.0


@needs_ros
def test_cli_refuses_an_unsupported_robot(master):
    out = subprocess.run([sys.executable, "-m", "vfnav.cli", "ros", "manipulator-circle",
                          "--duration", "5"], env=master["env"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2 and "drives robots" in out.stderr


@needs_ros
def test_record_writes_a_run_log_of_the_live_robot(master, rig, tmp_path):
    pytest.importorskip("mcap")
    pytest.importorskip("mcap_ros2")
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from vfnav.adapters import mcap as vm

    scn = _scenario_file(master["tmp"], "ellipse-singular",
                         runs=[{"label": "reach", "field": {"speed": 1.0, "gain": {
                             "type": "reach_quadratic", "delta_0": "reach"}}}])
    out = tmp_path / "live.mcap"
    r = rig(scn, node_args=["--record", str(out)], sim_args=["--start", "2.6", "0.3"],
            duration=6.0)
    _, summary = r.wait()
    assert out.is_file() and not list(tmp_path.glob(".*partial*"))   # renamed into place
    topics: dict[str, list] = {}
    with open(out, "rb") as fh:
        rd = make_reader(fh, decoder_factories=[DecoderFactory()], validate_crcs=True)
        for _, channel, msg, dec in rd.iter_decoded_messages(log_time_order=False):
            topics.setdefault(channel.topic, []).append((msg.log_time, dec))
        fh.seek(0)
        rd = make_reader(fh)
        attachments = {a.name for a in rd.iter_attachments()}
        metadata = {m.name: m.metadata for m in rd.iter_metadata()}
    # oracle for the channels: the log `vfnav run` writes for the same scenario
    ref = tmp_path / "run"
    scenarios.run_scenario(scenarios.load(scn), ref, duration=0.5, animation=False)
    with open(ref / "run.mcap", "rb") as fh:
        ref_topics = {c.topic for c in make_reader(fh).get_summary().channels.values()}
    ns = vm.topic_namespace("reach")
    run_channels = {t.rsplit("/", 1)[1] for t in ref_topics}
    assert {"tf", "pose", "trail", "field", "state", "signals", "curve", "obstacles"} <= \
        run_channels
    assert run_channels <= {t[len(ns) + 1:] for t in topics}
    assert all(t.startswith(ns + "/") for t in topics)
    assert {"scenario.yaml", "summary.json"} <= attachments
    assert json.loads(metadata["vfnav"]["modes"]) == list(vros.MODES)
    # messages in the file follow time on every channel
    for topic, msgs in topics.items():
        t_ns = np.array([m[0] for m in msgs])
        assert np.all(np.diff(t_ns) >= 0), topic
    poses = topics[f"{ns}/pose"]
    assert np.all(np.diff([m[0] for m in poses]) > 0)                # one per cycle
    # exact counts: the pose channel has one message per cycle with a state (every cycle but
    # the `waiting` ones, before the first odometry), the signals channel one per cycle
    c, modes = summary["counts"], summary["modes"]
    cycles = c["commands"] + c["stops"]
    assert len(poses) == cycles - modes.get("waiting", 0) == summary["record"]["poses"]
    assert len(topics[f"{ns}/tf"]) == len(poses) == len(topics[f"{ns}/state"])
    sig = topics[f"{ns}/signals"]
    assert len(sig) == cycles
    assert [m[1].pose.position.x for m in poses[-3:]] == [
        m[1].position[0] for m in topics[f"{ns}/state"][-3:]]
    # D: finite on every cycle that computed a command (NaN on stops: no state, or too old),
    # and at the end below the scenario's threshold as in _integrator_converged
    mode = np.array([m[1].mode for m in sig], dtype=int)
    D = np.array([m[1].d for m in sig])
    commanded = ~np.isin(mode, [vros.MODES.index("waiting"), vros.MODES.index("stale")])
    assert commanded.sum() == c["commands"] and np.all(np.isfinite(D[commanded]))
    assert np.all(np.isnan(D[~commanded]))
    t = np.array([m[0] for m in sig])[commanded] * 1e-9
    ok, info = _integrator_converged(D[commanded], t, scenarios.load(scn).convergence.distance,
                                     2 / 1.2**2)
    assert ok, info
    lat = np.array([m[1].latency for m in sig])[commanded]
    assert np.all((lat > 0) & (lat < 1.0))
    assert len(topics[f"{ns}/curve"]) >= 1 and len(topics[f"{ns}/trail"]) >= 2
