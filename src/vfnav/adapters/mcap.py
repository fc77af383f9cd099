"""MCAP logs of vfnav runs, for robotics viewers (Foxglove, Lichtblick, Rerun).

:class:`McapLog` writes one MCAP file from timestamps and arrays (so a finished run and a live
robot use the same writer); :func:`write_run_log` turns a run folder (``timeseries.npz``, and
``scenario.yaml`` and ``metrics.json`` when present) into ``run.mcap``; :func:`write_run_csv`
writes the same time series as one CSV table.

Encoding: ROS 2 messages (``ros2msg`` schemas, CDR payloads, the ``ros2`` profile), written
with the ``mcap`` library; the CDR bytes are packed here (:class:`_Cdr`, a few microseconds a
message, where a generic dictionary encoder costs tens to a hundred) and read back in the tests
with ``mcap-ros2-support``'s decoder. The schema text travels in the file, so no ROS
installation is needed to read it. ROS 2 rather than Foxglove's JSON schemas because, by their
documentation, the open viewers decode it without plugins: Foxglove and Lichtblick decode any
ROS 2 message from its embedded schema (``visualization_msgs/MarkerArray`` and ``nav_msgs/Path``
in the 3D panel, any numeric field in the plot panel); Rerun (0.28 and later) turns
``tf2_msgs/TFMessage`` and ``geometry_msgs/PoseStamped`` into transforms and poses and decodes
the other messages by reflection (data columns, not drawn), and does not read JSON-encoded
messages. The definitions are the standard ROS 2 ones (``visualization_msgs/Marker`` without
the texture and mesh-file fields Humble added; viewers read the definition in the file).

Topics of a run folder (``<ns>`` is a run label made topic-safe, ``/<run>`` for a run with one
start, ``/<run>/start<k>`` for the k-th start of a run with several):

- ``/<ns>/tf`` (``tf2_msgs/TFMessage``): the transform ``world -> <ns>/robot``, every step;
- ``/<ns>/pose`` (``geometry_msgs/PoseStamped``): the same pose, every step;
- ``/<ns>/trail`` (``nav_msgs/Path``): the path flown so far, at :data:`TRAIL_RATE`;
- ``/<ns>/field`` (``visualization_msgs/MarkerArray``): unit field arrows on a grid around the
  guided point, at :data:`FIELD_RATE` (2D and 3D curves);
- ``/<ns>/state`` and ``/<ns>/signals``: every array of the trace in ``timeseries.npz``, one
  message per step (a generated ``vfnav_msgs/msg/Signals`` of float64 fields, see
  :meth:`McapLog.add_signals`): ``state`` holds ``x``, ``position``, ``u``, ``u_command``,
  ``D`` (as ``d``), ``D_o``, ``extras/*``; ``signals`` the controller's signals (``D`` as the
  field saw it, ``s``, ``speed_error``, ``beta``, ``thrust``, ``body_rates`` ...). A plot panel
  picks ``/main/state.d`` or ``/main/signals.body_rates[0]``. One message for all signals of a
  step, not a topic per signal, keeps the log's cost a few percent of a run; the metadata
  record lists each signal's field name;
- ``/<run>/curve`` (``MarkerArray``, one line strip): the curve at t = 0, and at
  :data:`CURVE_RATE` when it moves;
- ``/<run>/obstacles`` (``MarkerArray``: spheres, cubes, cylinders, closed line strips): the
  obstacles present, again at each time the set changes.

Times: ``log_time = publish_time = round(t 1e9)`` ns, ``t`` the simulated time (so the file
starts at the Unix epoch plus the run's start); header stamps carry the same time. Positions in
the world frame (z up, m); 2D positions get z = 0. Attachments ``scenario.yaml`` and
``metrics.json`` and the metadata record ``vfnav`` say what ran.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import struct
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["McapLog", "write_run_log", "write_run_csv", "read_timeseries",
           "layout", "topic_namespace", "LAYOUT_FILE", "FIELD_RATE", "CURVE_RATE", "TRAIL_RATE",
           "TRAIL_POINTS", "WORLD_FRAME", "MCAP_EXTRA"]

#: Rate of the field arrows around the robot, Hz (a grid of arrows is a large message).
FIELD_RATE = 1.0
#: Rate at which a time-varying curve is sampled and logged, Hz.
CURVE_RATE = 5.0
#: Rate of the trail (the path so far), Hz.
TRAIL_RATE = 2.0
#: Most poses in one trail message (the trail is decimated evenly beyond that).
TRAIL_POINTS = 500
#: Samples of a curve's line strip.
CURVE_POINTS = 400
#: Arrows per side of the field grid (2D: side^2 arrows, 3D: side^3).
FIELD_SIDE = {2: 7, 3: 3}
#: The root frame.
WORLD_FRAME = "world"
#: What to install for MCAP logs.
MCAP_EXTRA = 'pip install "vfnav[mcap]"'
#: The Foxglove / Lichtblick layout shipped with vfnav (for the namespace ``/main``).
LAYOUT_FILE = Path(__file__).with_name("data") / "vfnav-layout.json"

# ------------------------------------------------------------------ ROS 2 definitions
_SEP = "=" * 80
_DEFS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "std_msgs/Float64": "float64 data\n",
    "std_msgs/MultiArrayDimension": "string label\nuint32 size\nuint32 stride\n",
    "std_msgs/MultiArrayLayout": "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n",
    "std_msgs/Float64MultiArray": "std_msgs/MultiArrayLayout layout\nfloat64[] data\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    "geometry_msgs/Transform": "geometry_msgs/Vector3 translation\n"
                               "geometry_msgs/Quaternion rotation\n",
    "geometry_msgs/TransformStamped": "std_msgs/Header header\nstring child_frame_id\n"
                                      "geometry_msgs/Transform transform\n",
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "nav_msgs/Path": "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
    "visualization_msgs/Marker": (
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n"
        "int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n"
        "int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n"
        "int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
        "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n"
        "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n"
        "builtin_interfaces/Duration lifetime\nbool frame_locked\n"
        "geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring text\n"
        "string mesh_resource\nbool mesh_use_embedded_materials\n"),
    "visualization_msgs/MarkerArray": "visualization_msgs/Marker[] markers\n",
}
_ARROW, _CUBE, _SPHERE, _CYLINDER, _LINE_STRIP = 0, 1, 2, 3, 4
_DELETEALL = 3
_COLORS = {"curve": (0.1, 0.45, 0.95, 1.0), "obstacle": (0.85, 0.2, 0.15, 0.6),
           "field": (0.3, 0.3, 0.3, 0.8), "trail": (0.95, 0.55, 0.1, 1.0)}


def _msgdef(name: str) -> str:
    """The full ROS 2 definition text of ``name``: its own, then each type it uses."""
    order: list[str] = []

    def visit(n: str) -> None:
        for line in _DEFS[n].splitlines():
            typ = line.split()[0].split("[")[0]
            if "/" in typ and typ not in order and typ != name:
                order.append(typ)
                visit(typ)

    visit(name)
    parts = [_DEFS[name]] + [f"{_SEP}\nMSG: {n}\n{_DEFS[n]}" for n in order]
    return "".join(parts)


def _schema_name(name: str) -> str:
    pkg, typ = name.split("/")
    return f"{pkg}/msg/{typ}"


def topic_namespace(label: str) -> str:
    """The topic namespace of a trace label: ``main`` -> ``/main``, ``run#2`` -> ``/run/start2``.

    Parameters
    ----------
    label : str
        A trace label of ``timeseries.npz`` (``<run>`` or ``<run>#<k>``).

    Returns
    -------
    str
        The namespace: characters other than letters, digits and ``_`` become ``_``, and a
        leading digit gets a ``_`` (ROS 2 topic names).
    """
    run, _, k = label.partition("#")
    parts = [re.sub(r"\W", "_", run, flags=re.ASCII) or "_"]
    if parts[0][0].isdigit():
        parts[0] = "_" + parts[0]
    if k:
        parts.append(f"start{re.sub(r'[^0-9A-Za-z_]', '_', k)}")
    return "/" + "/".join(parts)


class _Cdr:
    """One message in little-endian plain CDR (XCDR1), the ROS 2 wire format.

    Each primitive is aligned to its size, counted from the end of the 4-byte encapsulation
    header; strings are a length (with the NUL) and the bytes; sequences a count and the items.
    """

    __slots__ = ("b",)

    def __init__(self) -> None:
        self.b = bytearray(b"\x00\x01\x00\x00")   # PLAIN_CDR, little-endian

    def _align(self, n: int) -> None:
        self.b += b"\x00" * (-(len(self.b) - 4) % n)

    def u8(self, v: int) -> None:
        self.b.append(v)

    def u32(self, v: int) -> None:
        self._align(4)
        self.b += _U32.pack(v)

    def i32(self, v: int) -> None:
        self._align(4)
        self.b += _I32.pack(v)

    def f64(self, a: Any) -> None:
        a = np.ascontiguousarray(a, dtype="<f8")
        if a.size:
            self._align(8)
            self.b += a.tobytes()

    def f32(self, a: Any) -> None:
        a = np.ascontiguousarray(a, dtype="<f4")
        if a.size:
            self._align(4)
            self.b += a.tobytes()

    def string(self, s: str) -> None:
        e = s.encode("utf-8") + b"\x00"
        self.u32(len(e))
        self.b += e

    def header(self, t_ns: int, frame: str) -> None:
        sec, nsec = divmod(int(t_ns), 1_000_000_000)
        self.i32(sec)
        self.u32(nsec)
        self.string(frame)


_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")
_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def _times_ns(t: Any, name: str = "t") -> np.ndarray:
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(t < 0):
        raise ValueError(f"Expected `{name}` to be finite times >= 0 of shape (K,), got "
                         f"shape {t.shape}")
    return np.round(t * 1e9).astype(np.int64)


def _time_ns(t: Any) -> int:
    tn = _times_ns(t)
    if len(tn) != 1:
        raise ValueError(f"Expected `t` to be one time, got shape {np.shape(t)}")
    return int(tn[0])


def _points3(p: Any, name: str, k: int | None = None) -> np.ndarray:
    """Points as ``(K, 3)`` float arrays (2D points get z = 0)."""
    a = np.asarray(p, dtype=np.float64)
    if a.ndim == 1 and a.shape[0] in (2, 3) and k in (None, 1):
        a = a[None]
    if a.ndim != 2 or a.shape[-1] not in (2, 3) or (k is not None and a.shape[0] != k):
        want = f"({k}, 2 or 3)" if k is not None else "(J, 2 or 3)"
        raise ValueError(f"Expected `{name}` to have shape {want}, got {np.shape(p)}")
    if a.shape[-1] == 2:
        a = np.column_stack([a, np.zeros(len(a))])
    return a


def _stamped(prefix: _Cdr, t_ns: np.ndarray, frame: str, values: np.ndarray,
             child: str | None = None) -> np.ndarray:
    """K items ``header(t_k, frame)[, child], float64 values[k]`` laid out after ``prefix``.

    With constant strings the layout is the same for every k, so one item is laid out with
    :class:`_Cdr` and the times and numbers are written into copies of it.

    Returns
    -------
    numpy.ndarray of uint8, shape (K, L)
        The bytes of each item (without the prefix's).
    """
    m = _Cdr()
    m.b = bytearray(prefix.b)
    m._align(4)
    at = len(m.b)
    m.header(0, frame)
    if child is not None:
        m.string(child)
    m._align(8)
    K = len(t_ns)
    buf = np.tile(np.frombuffer(bytes(m.b[len(prefix.b):]), np.uint8), (K, 1))
    at -= len(prefix.b)
    sec, nsec = np.divmod(t_ns, 1_000_000_000)
    buf[:, at:at + 4] = sec.astype("<i4").view(np.uint8).reshape(K, 4)
    buf[:, at + 4:at + 8] = nsec.astype("<u4").view(np.uint8).reshape(K, 4)
    vals = np.ascontiguousarray(values, "<f8").reshape(K, -1).view(np.uint8)
    return np.hstack([buf, vals])


def _messages(prefix: _Cdr, rows: np.ndarray) -> list[bytes]:
    head = bytes(prefix.b)
    return [head + r.tobytes() for r in rows]


def _field_name(name: str, taken: set[str]) -> str:
    """A ROS 2 field name for ``name`` (lower case, ``_`` between words), not in ``taken``."""
    f = re.sub(r"_+", "_", re.sub(r"\W", "_", name, flags=re.ASCII).lower()).strip("_")
    f = f if f and f[0].isalpha() else f"f_{f}".rstrip("_")
    out, i = f, 2
    while out in taken:
        out, i = f"{f}_{i}", i + 1
    return out


class McapLog:
    """A MCAP log of ROS 2 messages: poses, trails, curves, obstacles, field arrows, signals.

    The file is written under a temporary name beside ``path`` and renamed to ``path`` by
    :meth:`close`, so a log that was not closed (an error, a crash) never looks complete; used
    as a context manager, an exception discards it. Messages are buffered and written in time
    order at :meth:`flush` (called by :meth:`close`, and whenever ``buffer`` messages wait), so
    array calls for whole runs still give a file whose chunks follow time. Each method takes
    one time (a live robot, step by step) or, where it says so, arrays of K times.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file to write; its folder must exist.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    buffer : int
        Messages held before they are written out in time order.

    Examples
    --------
    >>> log = McapLog("run.mcap")                                  # doctest: +SKIP
    >>> log.add_poses("/robot", t, p, quaternion=q)                # doctest: +SKIP
    >>> log.add_signal("/robot", "D", t, D)                        # doctest: +SKIP
    >>> log.close()                                                # doctest: +SKIP
    """

    def __init__(self, path: str | Path, *, compression: str = "zstd",
                 buffer: int = 200_000) -> None:
        from mcap.writer import CompressionType, Writer

        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                 "none": CompressionType.NONE}
        if compression not in kinds:
            raise TypeError(f"Expected `compression` to be one of {sorted(kinds)}, got "
                            f"{compression!r}")
        if int(buffer) < 1:
            raise ValueError(f"Expected `buffer` to be >= 1, got {buffer}")
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise ValueError(f"`path`: no such folder {self.path.parent}")
        self._tmp = self.path.with_name(f".{self.path.name}.partial-{os.getpid()}")
        self._file = open(self._tmp, "wb")  # noqa: SIM115 - closed by close() / abort()
        from .. import __version__

        self._writer = Writer(self._file, compression=kinds[compression])
        self._writer.start(profile="ros2", library=f"vfnav {__version__}")
        self._schemas: dict[tuple[str, str], int] = {}
        self._fields: dict[str, tuple[tuple[str, tuple[int, ...]], ...]] = {}
        self._names: dict[str, str] = {}
        self._channels: dict[str, int] = {}
        self._pending: list[tuple[int, int, int, bytes]] = []
        self._buffer = int(buffer)
        self._seq = 0
        self.closed = False

    # ----------------------------------------------------------------- plumbing
    def _channel(self, topic: str, name: str, text: str | None = None) -> int:
        """The channel of ``topic`` with schema ``name`` (a ``_DEFS`` type, or a generated
        definition ``text``); a topic keeps the schema it was first given."""
        if topic not in self._channels:
            text = _msgdef(name) if text is None else text
            if (name, text) not in self._schemas:
                self._schemas[(name, text)] = self._writer.register_schema(
                    _schema_name(name), "ros2msg", text.encode("utf-8"))
            self._channels[topic] = self._writer.register_channel(
                topic, "cdr", self._schemas[(name, text)])
        return self._channels[topic]

    def _put(self, topic: str, name: str, t_ns: int, msg: _Cdr) -> None:
        self._put_many(topic, name, np.array([t_ns]), [bytes(msg.b)])

    def _put_many(self, topic: str, name: str, t_ns: np.ndarray, data: Sequence[bytes],
                  text: str | None = None) -> None:
        if self.closed:
            raise ValueError(f"the log {self.path} is closed")
        cid = self._channel(topic, name, text)
        seq = self._seq
        self._pending.extend(zip(t_ns.tolist(), range(seq, seq + len(data)),
                                 [cid] * len(data), data, strict=True))
        self._seq += len(data)
        if len(self._pending) >= self._buffer:
            self.flush()

    def flush(self) -> None:
        """Write the buffered messages, in time order (ties in the order they were added)."""
        self._pending.sort()   # (time, sequence number, ...): the number is unique
        add = self._writer.add_message
        for t_ns, _, cid, data in self._pending:
            add(channel_id=cid, log_time=t_ns, data=data, publish_time=t_ns)
        self._pending.clear()

    # ----------------------------------------------------------------- content
    def add_poses(self, ns: str, t: Any, position: Any, quaternion: Any = None, *,
                  child_frame: str | None = None) -> None:
        """The robot's pose: a transform ``world -> <ns>/robot`` and a pose, per time.

        Parameters
        ----------
        ns : str
            Topic namespace (``/main``); topics ``<ns>/tf`` and ``<ns>/pose``.
        t : float or array_like, shape (K,)
            Times, s.
        position : array_like, shape (K, 3) or (K, 2)
            Robot origin in the world frame, m (2D: z = 0).
        quaternion : array_like, shape (K, 4), optional
            Orientation ``[x, y, z, w]`` (body to world); default the identity.
        child_frame : str, optional
            Name of the robot frame (default ``<ns without leading />/robot``).
        """
        tn = _times_ns(t)
        K = len(tn)
        p = _points3(position, "position", K)
        q = np.broadcast_to(_IDENTITY, (K, 4)) if quaternion is None else \
            np.asarray(quaternion, dtype=np.float64).reshape(K, -1) \
            if np.size(quaternion) == 4 * K else np.asarray(quaternion)
        if q.shape != (K, 4):
            raise ValueError(f"Expected `quaternion` to have shape ({K}, 4), got "
                             f"{np.shape(quaternion)}")
        child = child_frame or f"{ns.strip('/')}/robot"
        pq = np.column_stack([p, q])
        tf = _Cdr()
        tf.u32(1)   # one transform
        self._put_many(f"{ns}/tf", "tf2_msgs/TFMessage", tn,
                       _messages(tf, _stamped(tf, tn, WORLD_FRAME, pq, child)))
        ps = _Cdr()
        self._put_many(f"{ns}/pose", "geometry_msgs/PoseStamped", tn,
                       _messages(ps, _stamped(ps, tn, WORLD_FRAME, pq)))

    def add_path(self, ns: str, t: float, points: Any, *, name: str = "trail") -> None:
        """A path (the trail flown so far) at one time, as ``nav_msgs/Path``.

        Parameters
        ----------
        ns : str
            Topic namespace; topic ``<ns>/<name>``.
        t : float
            Time, s.
        points : array_like, shape (J, 3) or (J, 2)
            Positions in the world frame, m.
        name : str
            Last part of the topic name.
        """
        tn = _time_ns(t)
        p = _points3(points, "points") if np.size(points) else np.zeros((0, 3))
        m = _Cdr()
        m.header(tn, WORLD_FRAME)
        m.u32(len(p))
        pq = np.column_stack([p, np.broadcast_to(_IDENTITY, (len(p), 4))])
        if len(p) and (len(m.b) - 4) % 8:   # the first pose starts 4 bytes off: lay it alone
            m.header(tn, WORLD_FRAME)
            m.f64(pq[0])
            pq = pq[1:]
        # each pose ends on a multiple of 8 bytes, so all the others share one layout
        m.b += _stamped(m, np.full(len(pq), tn), WORLD_FRAME, pq).tobytes()
        self._put(f"{ns}/{name}", "nav_msgs/Path", tn, m)

    @staticmethod
    def _marker(m: _Cdr, t_ns: int, ns: str, mid: int, kind: int, *,
                center: Any = (0.0, 0.0, 0.0), scale: Any = (1.0, 1.0, 1.0),
                color: Sequence[float] = (0.0, 0.0, 0.0, 0.0), points: Any = None,
                action: int = 0) -> None:
        m.header(t_ns, WORLD_FRAME)
        m.string(ns)
        m.i32(mid)
        m.i32(kind)
        m.i32(action)
        m.f64(_points3(center, "center", 1)[0])
        m.f64(_IDENTITY)
        m.f64(scale)
        m.f32(color)
        m.i32(0)   # lifetime 0: forever
        m.u32(0)
        m.u8(0)    # frame_locked
        pts = np.zeros((0, 3)) if points is None else points
        m.u32(len(pts))
        m.f64(pts)
        m.u32(0)   # colors
        m.string("")   # text
        m.string("")   # mesh_resource
        m.u8(0)

    def _markers(self, topic: str, t_ns: int, items: list[dict[str, Any]]) -> None:
        """A MarkerArray that first deletes every marker of the topic, then adds ``items``."""
        m = _Cdr()
        m.u32(1 + len(items))
        self._marker(m, t_ns, "", 0, _ARROW, action=_DELETEALL)
        for it in items:
            self._marker(m, t_ns, **it)
        self._put(topic, "visualization_msgs/MarkerArray", t_ns, m)

    def add_curve(self, ns: str, t: float, points: Any, *, width: float = 0.03) -> None:
        """The curve at one time, as one line strip (replacing the previous one).

        Parameters
        ----------
        ns : str
            Topic namespace; topic ``<ns>/curve``.
        t : float
            Time, s.
        points : array_like, shape (M, 3) or (M, 2)
            Samples of the curve in the world frame, m.
        width : float
            Line width, m.
        """
        tn = _time_ns(t)
        p = _points3(points, "points")
        self._markers(f"{ns}/curve", tn, [dict(ns="curve", mid=0, kind=_LINE_STRIP,
                                               scale=(width, 0.0, 0.0),
                                               color=_COLORS["curve"], points=p)])

    def add_obstacles(self, ns: str, t: float, obstacles: Sequence[Mapping[str, Any]]
                      ) -> None:
        """The obstacles present at one time (replacing the previous set).

        Parameters
        ----------
        ns : str
            Topic namespace; topic ``<ns>/obstacles``.
        t : float
            Time, s.
        obstacles : sequence of mapping
            Each with ``kind`` and its numbers (world frame, m): ``sphere`` (``center``,
            ``radius``; in 2D drawn as a disc of height ``radius``), ``cylinder`` (``center``,
            ``radius``, ``height``, axis z), ``box`` (``center``, ``half_extents``),
            ``polygon`` (``vertices``, drawn as a closed line) -- the descriptions of
            ``registry.obstacle_geometry``.
        """
        tn = _time_ns(t)
        col = _COLORS["obstacle"]
        out: list[dict[str, Any]] = []
        for i, ob in enumerate(obstacles):
            kind = ob.get("kind")
            base = dict(ns="obstacles", mid=i, color=col)
            if kind in ("sphere", "cylinder"):
                d = 2 * float(ob["radius"])
                flat = len(ob["center"]) == 2
                h = float(ob["height"]) if kind == "cylinder" else (d / 2 if flat else d)
                out.append(dict(base, kind=_SPHERE if kind == "sphere" and not flat
                                else _CYLINDER, center=ob["center"], scale=(d, d, h)))
            elif kind == "box":
                he = np.asarray(ob["half_extents"], dtype=np.float64)
                size = 2 * (he if len(he) == 3 else np.append(he, 0.5 * he.min()))
                out.append(dict(base, kind=_CUBE, center=ob["center"], scale=size))
            elif kind == "polygon":
                v = _points3(ob["vertices"], f"obstacles[{i}].vertices")
                out.append(dict(base, kind=_LINE_STRIP, scale=(0.03, 0.0, 0.0),
                                points=np.vstack([v, v[:1]])))
            else:
                raise TypeError(f"obstacles[{i}].kind: expected sphere, cylinder, box or "
                                f"polygon, got {kind!r}")
        self._markers(f"{ns}/obstacles", tn, out)

    def add_field(self, ns: str, t: float, points: Any, vectors: Any) -> None:
        """Field arrows at one time (replacing the previous ones).

        Parameters
        ----------
        ns : str
            Topic namespace; topic ``<ns>/field``.
        t : float
            Time, s.
        points : array_like, shape (G, 3) or (G, 2)
            Tails of the arrows in the world frame, m.
        vectors : array_like, shape (G, 3) or (G, 2)
            The arrows, m (tail to head).
        """
        tn = _time_ns(t)
        p = _points3(points, "points")
        v = _points3(vectors, "vectors")
        if v.shape != p.shape:
            raise ValueError(f"Expected `vectors` to have the shape of `points` {p.shape}, "
                             f"got {v.shape}")
        length = np.linalg.norm(v, axis=-1)
        top = float(np.max(length, initial=0.0, where=np.isfinite(length)))
        shaft = 0.08 * top if top > 0 else 0.01
        out = [dict(ns="field", mid=i, kind=_ARROW, scale=(shaft, 2 * shaft, 2 * shaft),
                    color=_COLORS["field"], points=np.stack([p[i], p[i] + v[i]]))
               for i in range(len(p)) if np.all(np.isfinite(v[i]))]
        self._markers(f"{ns}/field", tn, out)

    def add_signals(self, ns: str, t: Any, signals: Mapping[str, Any], *,
                    topic: str = "signals") -> dict[str, str]:
        """Numeric signals, one message per time holding all of them, on ``<ns>/<topic>``.

        The message type (``vfnav_msgs/msg/Signals``, with a number when a file holds several
        different ones) is generated from the signals: a ``float64`` field per scalar signal,
        a ``float64[n]`` per vector or matrix (row-major). ROS 2 field names are lower case, so
        each name is lowercased with ``/`` and other signs as ``_`` (``D`` -> ``d``,
        ``signals/R_r`` -> ``signals_r_r``; a clash gets ``_2``); the definition keeps the
        original name and shape in a comment. Later calls on the topic (a live robot, step by
        step) must give the same names and shapes.

        Parameters
        ----------
        ns : str
            Topic namespace.
        t : float or array_like, shape (K,)
            Times, s.
        signals : mapping of str to array_like, each shape (K,) or (K, ...)
            The signals (for one time: scalars and arrays of any shape).
        topic : str
            Last part of the topic name.

        Returns
        -------
        dict
            Field name of each signal.
        """
        tn = _times_ns(t)
        K = len(tn)
        one = np.ndim(t) == 0
        cols, spec = [], []
        for name, v in signals.items():
            a = np.asarray(v, dtype=np.float64)
            a = a[None] if one else a
            if a.ndim == 0 or a.shape[0] != K:
                raise ValueError(f"Expected signal {name!r} to have shape ({K}, ...), got "
                                 f"{np.shape(v)}")
            cols.append(a.reshape(K, -1))
            spec.append((str(name), a.shape[1:]))
        full = f"{ns}/{topic}"
        spec_t = tuple(spec)
        if full in self._fields and self._fields[full] != spec_t:
            raise ValueError(f"`signals` of {full}: expected the names and shapes "
                             f"{self._fields[full]}, got {spec_t}")
        self._fields[full] = spec_t
        fields: dict[str, str] = {}
        lines = []
        for name, shape in spec:
            f = _field_name(name, set(fields.values()))
            fields[name] = f
            n = int(np.prod(shape))
            typ = "float64" if not shape else f"float64[{n}]"
            lines.append(f"{typ} {f}  # {name}, shape {tuple(shape)}\n")
        text = "".join(lines)
        if text not in self._names:
            self._names[text] = "vfnav_msgs/Signals" + (str(len(self._names) + 1)
                                                        if self._names else "")
        # every field is float64 and the first sits at offset 0: the body is the row's bytes
        body = np.ascontiguousarray(np.hstack(cols) if cols else np.zeros((K, 0)), "<f8")
        head = b"\x00\x01\x00\x00"
        self._put_many(full, self._names[text], tn, [head + r.tobytes() for r in body], text)
        return fields

    def add_attachment(self, name: str, data: bytes | str, media_type: str, *,
                       t: float = 0.0) -> None:
        """A file carried inside the log (the scenario, the metrics).

        Parameters
        ----------
        name : str
            File name (``scenario.yaml``).
        data : bytes or str
            Content (str is encoded as UTF-8).
        media_type : str
            MIME type (``application/yaml``, ``application/json``).
        t : float
            Log time of the attachment, s.
        """
        raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
        tn = _time_ns(t)
        self._writer.add_attachment(create_time=tn, log_time=tn, name=name,
                                    media_type=media_type, data=raw)

    def add_metadata(self, name: str, data: Mapping[str, Any]) -> None:
        """A metadata record: string keys and values (other values are written as JSON).

        Parameters
        ----------
        name : str
            Record name.
        data : mapping
            Its entries.
        """
        self._writer.add_metadata(name, {str(k): v if isinstance(v, str) else json.dumps(v)
                                         for k, v in data.items()})

    # ----------------------------------------------------------------- end
    def close(self) -> Path:
        """Write what is buffered, finish the file and give it its name.

        Returns
        -------
        Path
            The log.
        """
        if self.closed:
            return self.path
        try:
            self.flush()
            self._writer.finish()
            self._file.close()
            os.replace(self._tmp, self.path)
        except BaseException:
            self.abort()
            raise
        self.closed = True
        return self.path

    def abort(self) -> None:
        """Discard the log: nothing is left at ``path`` nor under the temporary name."""
        self.closed = True
        self._pending.clear()
        self._file.close()
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> McapLog:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


# ------------------------------------------------------------------------ run folders
def read_timeseries(folder: str | Path) -> dict[str, dict[str, np.ndarray]]:
    """The traces of a run folder's ``timeseries.npz``.

    Parameters
    ----------
    folder : str or Path
        A run folder (written by ``vfnav run``).

    Returns
    -------
    dict
        Per trace label, its arrays by key as in the npz (``t``, ``x``, ``D``,
        ``signals/beta`` ...), in the order of the file's ``traces``.

    Raises
    ------
    ValueError
        ``folder`` is not a folder or has no readable ``timeseries.npz``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"RUN_DIR: no such folder {folder}")
    path = folder / "timeseries.npz"
    if not path.is_file():
        raise ValueError(f"RUN_DIR: {folder} is not a vfnav run folder (no timeseries.npz)")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"RUN_DIR: cannot read {path}: {exc}") from None
    if "traces" not in data:
        raise ValueError(f"RUN_DIR: {path} has no `traces` array (not written by vfnav)")
    out: dict[str, dict[str, np.ndarray]] = {}
    for label in map(str, data["traces"]):
        arrays = {k[len(label) + 1:]: v for k, v in data.items()
                  if k.startswith(label + "/")}
        if "t" not in arrays:
            raise ValueError(f"RUN_DIR: {path} has no times `{label}/t`")
        out[label] = arrays
    return out


def _scenario_runs(text: str) -> tuple[Any, dict[str, Any]]:
    """The scenario of a run folder and its runs by label."""
    from ..scenarios import expand_runs, loads

    scn = loads(text, "scenario.yaml")
    return scn, {rc.label: rc for rc in expand_runs(scn)}


def _pose(arrays: Mapping[str, np.ndarray], robot: str | None
          ) -> tuple[np.ndarray, np.ndarray | None]:
    """Robot origin (K, 2 or 3) and orientation (K, 4) or None, from a trace and its robot."""
    from ..rotations import as_quat

    x, pos = arrays.get("x"), arrays["position"]
    if robot in ("quadcopter", "rotorpy") and x is not None and x.shape[1] >= 15:
        R = x[:, 6:15].reshape(-1, 3, 3)
        q = np.tile(_IDENTITY, (len(R), 1))
        good = np.all(np.isfinite(R), axis=(1, 2))
        q[good] = as_quat(R[good])
        return x[:, :3], q
    if robot in ("unicycle", "skid_steer") and x is not None and x.shape[1] == 3:
        yaw = x[:, 2]
        q = np.column_stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2),
                             np.cos(yaw / 2)])
        return x[:, :2], q
    if "extras/tool" in arrays:   # the arm: its tool
        return arrays["extras/tool"], None
    if pos.shape[1] in (2, 3):
        return pos, None
    return np.zeros((len(pos), 3)), None


def _trail(log: McapLog, ns: str, t: np.ndarray, p: np.ndarray) -> None:
    ok = np.all(np.isfinite(p), axis=-1)
    for tk in np.arange(t[0], t[-1] + 1e-9, 1.0 / TRAIL_RATE):
        k = int(np.searchsorted(t, tk, side="right"))
        sel = np.nonzero(ok[:k])[0]
        if len(sel) > TRAIL_POINTS:
            sel = sel[np.linspace(0, len(sel) - 1, TRAIL_POINTS).round().astype(int)]
        log.add_path(ns, float(t[max(k - 1, 0)]), p[sel])


def _field_arrows(log: McapLog, ns: str, fld: Any, t: np.ndarray, pos: np.ndarray,
                  spacing: float, time_varying: bool) -> None:
    dim = pos.shape[1]
    side = FIELD_SIDE[dim]
    offs = (np.arange(side) - (side - 1) / 2) * spacing
    grid = np.stack(np.meshgrid(*[offs] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    for tk in np.arange(t[0], t[-1] + 1e-9, 1.0 / FIELD_RATE):
        k = min(int(np.searchsorted(t, tk)), len(t) - 1)
        if not np.all(np.isfinite(pos[k])):
            continue
        P = pos[k] + grid
        try:
            V = np.asarray(fld.velocity(P, float(t[k]) if time_varying else 0.0))
        except (ValueError, ArithmeticError):   # a point where the field is not defined
            continue
        n = np.linalg.norm(V, axis=-1, keepdims=True)
        V = 0.8 * spacing * V / np.where(n > 0, n, 1.0)
        log.add_field(ns, float(t[k]), P, V)


def _run_geometry(log: McapLog, ns: str, rc: Any, t_end: float
                  ) -> tuple[Any, float, bool]:
    """Curve and obstacles of one run; returns its field (or None), arrow spacing, motion."""
    from ..scenarios import registry as R

    bc = R.build_curve(rc.curve)
    curve = bc.curve
    s = np.linspace(*curve.interval, CURVE_POINTS)
    fld = None
    spacing = 0.1
    tv = bool(curve.time_varying)
    if bc.joint_curve is not None:   # the arm: draw the tool's circle
        c, r, nrm = (np.asarray(bc.joint_curve.center, dtype=np.float64),
                     float(bc.joint_curve.radius), np.asarray(bc.joint_curve.tool_axis))
        e1 = np.cross(nrm, [1.0, 0.0, 0.0] if abs(nrm[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(nrm / np.linalg.norm(nrm), e1)
        a = np.linspace(0, 2 * math.pi, CURVE_POINTS)
        log.add_curve(ns, 0.0, c + r * (np.outer(np.cos(a), e1) + np.outer(np.sin(a), e2)))
    elif curve.dim in (2, 3):
        times = np.arange(0.0, t_end + 1e-9, 1.0 / CURVE_RATE) if tv else np.zeros(1)
        for tk in times:
            log.add_curve(ns, float(tk), curve.point(s, float(tk)))
        pts = curve.point(s, 0.0)
        spacing = float(np.max(np.ptp(pts, axis=0))) / 12
        try:
            fld, _ = R.build_field(rc.field, curve, None, None)
        except (TypeError, ValueError):   # e.g. a gain that needs the singular set
            fld = None
    obs = [R.obstacle_geometry(o) for o in rc.obstacles]
    for t0 in sorted({0.0} | {float(o["appear_at"]) for o in obs}):
        if t0 <= t_end:
            log.add_obstacles(ns, t0, [o for o in obs if o["appear_at"] <= t0])
    return fld, spacing, tv


def write_run_log(folder: str | Path, out: str | Path | None = None, *,
                  metrics: Mapping[str, Any] | None = None, field: bool = True) -> Path:
    """Write the MCAP log of a run folder.

    Parameters
    ----------
    folder : str or Path
        A run folder: ``timeseries.npz``, and ``scenario.yaml`` (curves, obstacles, robot
        type, field) and ``metrics.json`` when present.
    out : str or Path, optional
        The log (default ``<folder>/run.mcap``); written under a temporary name and renamed.
    metrics : mapping, optional
        The metrics, when ``metrics.json`` is not written yet.
    field : bool
        Log the field arrows around the robot (they need the field rebuilt from the scenario).

    Returns
    -------
    Path
        The log.

    Raises
    ------
    ValueError
        ``folder`` is not a run folder, or ``out``'s folder does not exist.
    """
    folder = Path(folder)
    traces = read_timeseries(folder)
    out = Path(out) if out is not None else folder / "run.mcap"
    scn_text = (folder / "scenario.yaml").read_text("utf-8") \
        if (folder / "scenario.yaml").is_file() else None
    if metrics is None and (folder / "metrics.json").is_file():
        metrics = json.loads((folder / "metrics.json").read_text("utf-8"))
    scn, runs = _scenario_runs(scn_text) if scn_text is not None else (None, {})
    from .. import __version__

    with McapLog(out) as log:
        t_end = max(float(a["t"][-1]) for a in traces.values() if len(a["t"]))
        geo: dict[str, tuple[Any, float, bool]] = {}
        for label, rc in runs.items():
            geo[label] = _run_geometry(log, topic_namespace(label), rc, t_end)
        fields: dict[str, dict[str, str]] = {}
        topics: dict[str, str] = {}
        for label, arrays in traces.items():
            ns = topic_namespace(label)
            topics[label] = ns
            t = arrays["t"]
            if not len(t):
                continue
            rc = runs.get(label.partition("#")[0])
            p, q = _pose(arrays, rc.robot.type if rc is not None else None)
            log.add_poses(ns, t, p, q)
            _trail(log, ns, t, p)
            series = {k: v for k, v in arrays.items()
                      if k != "t" and v.dtype.kind in "fiub" and v.ndim >= 1 and len(v) == len(t)}
            state = {k: v for k, v in series.items() if not k.startswith("signals/")}
            sig = {k[len("signals/"):]: v for k, v in series.items() if k.startswith("signals/")}
            fields[label + "/state"] = log.add_signals(ns, t, state, topic="state")
            if sig:
                fields[label + "/signals"] = log.add_signals(ns, t, sig, topic="signals")
            fg = geo.get(label.partition("#")[0])
            if field and fg is not None and fg[0] is not None and \
                    arrays["position"].shape[1] in (2, 3):
                _field_arrows(log, ns, fg[0], t, arrays["position"], fg[1], fg[2])
        if scn_text is not None:
            log.add_attachment("scenario.yaml", scn_text, "application/yaml")
        if metrics is not None:
            log.add_attachment("metrics.json", json.dumps(metrics, indent=2),
                               "application/json")
        meta = {"library": f"vfnav {__version__}", "traces": topics,
                "scenario": scn.name if scn is not None else "",
                "title": scn.title if scn is not None else "",
                "status": str(metrics.get("status", "")) if metrics is not None else "",
                "fields": fields}
        log.add_metadata("vfnav", meta)
    return out


def write_run_csv(folder: str | Path, out: str | Path | None = None) -> Path:
    """Write a run folder's time series as one CSV table (one row per trace and step).

    Columns: ``trace``, ``t``, then every array of the traces flattened row-major
    (``x[0]`` ... ``signals/body_rates[2]``; scalars by their key); a trace without an array
    leaves its cells empty.

    Parameters
    ----------
    folder : str or Path
        A run folder.
    out : str or Path, optional
        The table (default ``<folder>/timeseries.csv``); written under a temporary name and
        renamed.

    Returns
    -------
    Path
        The table.
    """
    folder = Path(folder)
    traces = read_timeseries(folder)
    out = Path(out) if out is not None else folder / "timeseries.csv"
    if not out.parent.is_dir():
        raise ValueError(f"--out: no such folder {out.parent}")
    cols: dict[str, None] = {}
    flat: dict[str, dict[str, np.ndarray]] = {}
    for label, arrays in traces.items():
        K = len(arrays["t"])
        f: dict[str, np.ndarray] = {}
        for key, v in arrays.items():
            if key == "t" or v.dtype.kind not in "fiub" or v.ndim < 1 or len(v) != K:
                continue
            if v.ndim == 1:
                f[key] = v
            else:
                for idx in np.ndindex(*v.shape[1:]):
                    f[f"{key}[{','.join(map(str, idx))}]"] = v[(slice(None),) + idx]
        cols.update(dict.fromkeys(f))
        flat[label] = f
    tmp = out.with_name(f".{out.name}.partial-{os.getpid()}")
    try:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["trace", "t", *cols])
            for label, arrays in traces.items():
                f = flat[label]
                series = [f.get(c) for c in cols]
                for k, tk in enumerate(arrays["t"]):
                    w.writerow([label, repr(float(tk)),
                                *("" if s is None else repr(float(s[k])) for s in series)])
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out


def layout(namespace: str = "/main") -> dict[str, Any]:
    """The Foxglove / Lichtblick layout for one trace namespace.

    Parameters
    ----------
    namespace : str
        The namespace whose topics the panels show (the shipped file uses ``/main``, the
        namespace of a scenario with one run and one start).

    Returns
    -------
    dict
        The layout (``json.dump`` it and import it with Layouts > Import).
    """
    text = LAYOUT_FILE.read_text("utf-8")
    return json.loads(text.replace('"/main/', f'"{namespace}/').replace(
        '"main/robot"', f'"{namespace.strip("/")}/robot"'))

