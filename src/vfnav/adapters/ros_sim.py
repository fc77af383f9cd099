"""A simulated robot on ROS 1 topics: vfnav's own models stepped in real time.

``python -m vfnav.adapters.ros_sim SCENARIO --duration 10 --record run.npz`` builds the robot
model, its disturbances and its start of a scenario (as ``vfnav run`` does), publishes its state
(``nav_msgs/Odometry`` with the twist in the body frame, or ``geometry_msgs/PoseStamped`` as a
motion-capture system would) and applies the last command it received (zero-order hold), on the
same topics :mod:`vfnav.adapters.ros` uses by default. It stands in for the robot in the tests
and for trying the node without hardware.

The dynamics advance in steps of ``control_dt / substeps`` (the scenario's) to follow the wall
clock; the robot is held at its start until the first command arrives (so the node's start-up
does not count). ``--silent-after T`` stops publishing the state T seconds after the start
(the commands are still applied), which is how the tests exercise the node's watchdog.
At exit (``--duration`` elapsed, SIGTERM or SIGINT) ``--record`` gets ``t`` (K,), ``x``
(K, state_dim), ``position`` (K, n), ``u`` (K, input_dim) (the command held at ``t``),
``cmd_t`` (M,) and ``cmd_u`` (M, input_dim) (each command as received, time since the start).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["main"]

#: Most integration steps taken in one catch-up with the wall clock (after a stall the robot
#: is simulated in slow motion instead of jumping).
MAX_CATCH_UP = 2000


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m vfnav.adapters.ros_sim",
                                description="A vfnav model on ROS topics (for tests and demos).")
    p.add_argument("scenario")
    p.add_argument("--run", default=None)
    p.add_argument("--start", type=float, nargs="+", default=None,
                   help="start position (default: the scenario's first start)")
    p.add_argument("--duration", type=float, required=True,
                   help="simulated seconds after the first command (real time), then exit")
    p.add_argument("--wait", type=float, default=60.0,
                   help="longest wait for the first command, s")
    p.add_argument("--state-output", choices=("odometry", "pose"), default="odometry")
    p.add_argument("--state-rate", type=float, default=None,
                   help="state messages per second (default: the scenario's control rate)")
    p.add_argument("--silent-after", type=float, default=None)
    p.add_argument("--no-disturbance", action="store_true")
    p.add_argument("--command", choices=("acrorate", "attitude_target"), default="acrorate")
    p.add_argument("--thrust-full", type=float, default=None,
                   help="thrust (N) of AttitudeTarget.thrust = 1")
    p.add_argument("--record", default=None)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the simulated robot.

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments (default ``sys.argv[1:]``); ROS remappings ``a:=b`` pass through.

    Returns
    -------
    int
        0 on a normal exit, 2 for bad input.
    """
    from .. import scenarios
    from ..scenarios import registry as R
    from ..sim.models import skid_steer_wheel_speeds
    from .ros import SUPPORTED_ROBOTS, default_topics
    from .ros_env import import_rospy, messages

    argv = list(sys.argv[1:] if argv is None else argv)
    remaps = [a for a in argv if ":=" in a]
    args = _parser().parse_args([a for a in argv if ":=" not in a])
    scn = scenarios.load(args.scenario)
    runs = scenarios.expand_runs(scn)
    rc = runs[0] if args.run is None else next(r for r in runs if r.label == args.run)
    kind = rc.robot.type
    if kind not in SUPPORTED_ROBOTS:
        print(f"ros_sim: robot type {kind!r} is not supported", file=sys.stderr)
        return 2
    probe = R.build_model(rc.robot)
    dist, force = (None, None)
    if not args.no_disturbance and rc.disturbances:
        from ..scenarios.registry import build_curve

        dist, force = R.combine_disturbances(list(rc.disturbances), rc.robot, probe.input_dim,
                                             build_curve(rc.curve).curve, probe.position)
    model = R.build_model(rc.robot, force)
    x = R.initial_states(rc.initial, rc.robot, model)[0]
    if args.start is not None:
        s = np.array(args.start, dtype=np.float64)
        if kind == "quadcopter":
            x = model.make_state(s, np.zeros(3), x[6:15].reshape(3, 3))
        elif kind in ("unicycle", "skid_steer"):
            x = np.array([s[0], s[1], s[2] if len(s) > 2 else x[2]])
        else:
            x = s[: len(x)]
    control_dt = 1.0 / scn.time.control_rate
    dt = control_dt / scn.time.substeps
    state_dt = 1.0 / (args.state_rate or scn.time.control_rate)

    rospy = import_rospy()
    m = messages()
    rospy.init_node("vfnav_sim", argv=remaps, disable_signals=True)
    tp = default_topics(kind)
    lock = threading.Lock()
    u_cmd = np.zeros(model.input_dim)
    started = threading.Event()
    t_start = [0.0]
    cmd_log: list[tuple[float, np.ndarray]] = []

    def set_command(u: np.ndarray) -> None:
        nonlocal u_cmd
        now = time.monotonic()
        with lock:
            if not started.is_set():
                t_start[0] = now
                started.set()
            u_cmd = u
            cmd_log.append((now - t_start[0], u.copy()))

    if kind == "quadcopter":
        if args.command == "acrorate":
            rospy.Subscriber(tp.acrorate, m.Quaternion, lambda q: set_command(
                np.array([q.w, q.x, q.y, q.z], dtype=np.float64)), queue_size=1,
                tcp_nodelay=True)
        else:
            full = args.thrust_full or 2.0 * model.hover_thrust
            rospy.Subscriber(tp.attitude_target, m.AttitudeTarget, lambda a: set_command(
                np.array([a.thrust * full, a.body_rate.x, a.body_rate.y, a.body_rate.z])),
                queue_size=1, tcp_nodelay=True)
    else:
        def on_twist(tw: Any) -> None:
            if kind == "single_integrator":
                u = np.array([tw.linear.x, tw.linear.y, tw.linear.z])[: model.input_dim]
            elif kind == "unicycle":
                u = np.array([tw.linear.x, tw.angular.z])
            else:
                u = skid_steer_wheel_speeds(np.array([tw.linear.x, tw.angular.z]),
                                            rc.robot.a, rc.robot.b)
            set_command(np.asarray(u, dtype=np.float64))

        rospy.Subscriber(tp.cmd_vel, m.Twist, on_twist, queue_size=1, tcp_nodelay=True)
    if args.state_output == "odometry":
        pub = rospy.Publisher(tp.odom, m.Odometry, queue_size=1, tcp_nodelay=True)
    else:
        pub = rospy.Publisher(tp.pose, m.PoseStamped, queue_size=1, tcp_nodelay=True)

    def pose_parts(x: np.ndarray) -> tuple[np.ndarray, ...]:
        if kind == "quadcopter":
            p, v, Rm = x[0:3], x[3:6], x[6:15].reshape(3, 3)
            omega = u_cmd[1:4]
        elif kind == "single_integrator":
            p = np.zeros(3)
            p[: len(x)] = x
            v = np.zeros(3)
            v[: len(x)] = u_cmd
            Rm, omega = np.eye(3), np.zeros(3)
        else:
            p = np.array([x[0], x[1], 0.0])
            Rm = Rotation.from_euler("z", x[2]).as_matrix()
            if kind == "unicycle":
                vb, w = u_cmd
            else:
                from ..sim.models import skid_steer_body_velocity

                vb, w = skid_steer_body_velocity(u_cmd, rc.robot.a, rc.robot.b)
            v = Rm @ np.array([vb, 0.0, 0.0])
            omega = np.array([0.0, 0.0, w])
        q = Rotation.from_matrix(Rm).as_quat()
        return p, v, q, np.asarray(omega, dtype=np.float64), Rm

    def publish(x: np.ndarray) -> None:
        with lock:
            p, v, q, omega, Rm = pose_parts(x)
        stamp = rospy.Time.now()
        if args.state_output == "odometry":
            o = m.Odometry()
            o.header.stamp, o.header.frame_id, o.child_frame_id = stamp, "world", "base_link"
            pp = o.pose.pose
            pp.position.x, pp.position.y, pp.position.z = (float(c) for c in p)
            pp.orientation.x, pp.orientation.y, pp.orientation.z, pp.orientation.w = (
                float(c) for c in q)
            vb = Rm.T @ v       # the twist of an Odometry is in the child (body) frame
            o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.linear.z = (
                float(c) for c in vb)
            o.twist.twist.angular.x, o.twist.twist.angular.y, o.twist.twist.angular.z = (
                float(c) for c in omega)
            pub.publish(o)
        else:
            ps = m.PoseStamped()
            ps.header.stamp, ps.header.frame_id = stamp, "world"
            ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(c) for c in p)
            o = ps.pose.orientation
            o.x, o.y, o.z, o.w = (float(c) for c in q)
            pub.publish(ps)

    stop = threading.Event()
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda *a: stop.set())
    t_launch = time.monotonic()
    T, X, U = [], [], []
    t_sim = 0.0
    next_pub = time.monotonic()
    while not stop.is_set() and not rospy.is_shutdown():
        now = time.monotonic()
        if started.is_set():
            if t_sim >= args.duration:
                break
            target = now - t_start[0]
            n = 0
            while t_sim + dt <= target and n < MAX_CATCH_UP:
                with lock:
                    u = u_cmd.copy()
                if dist is not None:
                    u = u + np.asarray(dist(t_sim, x), dtype=np.float64)
                u = np.asarray(model.limit_input(u), dtype=np.float64)
                x = np.asarray(model.step(t_sim, x, u, dt), dtype=np.float64)
                t_sim += dt
                n += 1
            if n == MAX_CATCH_UP:   # stalled: do not jump, simulate the rest in slow motion
                t_start[0] = now - t_sim
            with lock:
                T.append(t_sim)
                X.append(x.copy())
                U.append(u_cmd.copy())
        elif now - t_launch > args.wait:
            print("ros_sim: no command arrived", file=sys.stderr)
            break
        silent = (args.silent_after is not None and started.is_set()
                  and t_sim >= args.silent_after)
        if not silent and np.all(np.isfinite(x)):
            publish(x)
        next_pub += state_dt
        delay = next_pub - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            next_pub = time.monotonic()
    if args.record:
        with lock:
            ct = np.array([c[0] for c in cmd_log])
            cu = np.array([c[1] for c in cmd_log]).reshape(-1, model.input_dim)
        Xa = np.array(X).reshape(-1, model.state_dim)
        np.savez(args.record, t=np.array(T), x=Xa, position=np.asarray(model.position(Xa)),
                 u=np.array(U).reshape(-1, model.input_dim), cmd_t=ct, cmd_u=cu,
                 state_dt=state_dt, dt=dt, silent_after=math.nan if args.silent_after is None
                 else args.silent_after)
    rospy.signal_shutdown("done")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
