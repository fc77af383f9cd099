"""Finding ROS 1's Python client library (rospy) and the message classes vfnav uses.

rospy comes from Debian (``apt-get install --no-install-recommends ros-core
python3-geometry-msgs python3-sensor-msgs python3-visualization-msgs python3-std-msgs``), not
from PyPI. Debian installs it for its own ``/usr/bin/python3`` in
``/usr/lib/python3/dist-packages``. A virtual environment of the same Python minor version
(Debian 12: 3.11) can use it when that folder is on ``sys.path``; :func:`import_rospy` appends
it at the *end* of ``sys.path`` (so every package of the environment keeps precedence), and only
in the process that asks for rospy (the node, the simulated robot, the ROS tests), never through
a ``.pth`` file that would affect every program of the environment.

Messages that Debian does not package (``nav_msgs``, ``mavros_msgs``, the thesis library's
``distancefield``) are generated at run time from their definition text with
``genpy.dynamic.generate_dynamic``; the generated classes carry the same MD5 checksums as the
packaged ones, so they talk to any ROS 1 node that uses the real packages.
"""

from __future__ import annotations

import os
import sys
from functools import cache
from types import SimpleNamespace
from typing import Any

__all__ = ["ROS_INSTALL_HINT", "DIST_PACKAGES", "RosUnavailableError", "import_rospy",
           "messages", "MD5"]

#: The command that installs what :func:`import_rospy` needs (Debian 12, as root).
ROS_INSTALL_HINT = ("apt-get install -y --no-install-recommends ros-core python3-geometry-msgs "
                    "python3-sensor-msgs python3-visualization-msgs python3-std-msgs")

#: Where Debian installs rospy; ``VFNAV_ROS_DIST_PACKAGES`` overrides it.
DIST_PACKAGES = os.environ.get("VFNAV_ROS_DIST_PACKAGES", "/usr/lib/python3/dist-packages")


class RosUnavailableError(ImportError):
    """rospy (or a message package vfnav needs) cannot be imported; the message says what to
    install."""


def import_rospy() -> Any:
    """Import rospy, appending Debian's ``dist-packages`` at the end of ``sys.path`` if needed.

    Returns
    -------
    module
        ``rospy``.

    Raises
    ------
    RosUnavailableError
        When rospy or the standard message packages cannot be imported (names the packages to
        install and the Python version they need).
    """
    try:
        import rospy  # noqa: F401
    except ImportError:
        if os.path.isdir(DIST_PACKAGES) and DIST_PACKAGES not in sys.path:
            sys.path.append(DIST_PACKAGES)
    try:
        import genpy.dynamic  # noqa: F401
        import geometry_msgs.msg  # noqa: F401
        import rospy
        import std_msgs.msg  # noqa: F401
        import visualization_msgs.msg  # noqa: F401
    except ImportError as exc:
        raise RosUnavailableError(
            f"ROS 1 (rospy) is not importable ({exc}). On Debian 12 install it as root with "
            f"`{ROS_INSTALL_HINT}`; it is found in {DIST_PACKAGES} (set VFNAV_ROS_DIST_PACKAGES "
            f"to change that) and needs Python {sys.version_info.major}.{sys.version_info.minor}"
            " to be the Python Debian built it for (3.11 on Debian 12).") from exc
    return rospy


# --------------------------------------------------------------------- message definitions
_HEADER = "uint32 seq\ntime stamp\nstring frame_id\n"
_POINT = "float64 x\nfloat64 y\nfloat64 z\n"
_QUATERNION = "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
_POSE = "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
_VECTOR3 = _POINT
_TWIST = "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"
_POINT32 = "float32 x\nfloat32 y\nfloat32 z\n"

_DEPS = {
    "std_msgs/Header": _HEADER,
    "geometry_msgs/Point": _POINT,
    "geometry_msgs/Quaternion": _QUATERNION,
    "geometry_msgs/Pose": _POSE,
    "geometry_msgs/Vector3": _VECTOR3,
    "geometry_msgs/Twist": _TWIST,
    "geometry_msgs/PoseWithCovariance": "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/TwistWithCovariance": "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    "geometry_msgs/Point32": _POINT32,
    "geometry_msgs/Polygon": "geometry_msgs/Point32[] points\n",
}

#: Definitions (fields in order; comments left out, they do not enter the checksum) and the
#: dependency types each one needs, in the order genpy wants them.
DEFINITIONS: dict[str, tuple[str, tuple[str, ...]]] = {
    "nav_msgs/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
        ("std_msgs/Header", "geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose",
         "geometry_msgs/Point", "geometry_msgs/Quaternion", "geometry_msgs/TwistWithCovariance",
         "geometry_msgs/Twist", "geometry_msgs/Vector3")),
    "nav_msgs/Path": (
        "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
        ("std_msgs/Header", "geometry_msgs/PoseStamped", "geometry_msgs/Pose",
         "geometry_msgs/Point", "geometry_msgs/Quaternion")),
    # mavros_msgs/AttitudeTarget of ROS 1 mavros (body rates + normalized thrust)
    "mavros_msgs/AttitudeTarget": (
        "std_msgs/Header header\nuint8 type_mask\nuint8 IGNORE_ROLL_RATE = 1\n"
        "uint8 IGNORE_PITCH_RATE = 2\nuint8 IGNORE_YAW_RATE = 4\nuint8 IGNORE_THRUST = 64\n"
        "uint8 IGNORE_ATTITUDE = 128\ngeometry_msgs/Quaternion orientation\n"
        "geometry_msgs/Vector3 body_rate\nfloat32 thrust\n",
        ("std_msgs/Header", "geometry_msgs/Quaternion", "geometry_msgs/Vector3")),
    # the thesis library (adrianomcr/vectorfield_stack, distancefield/msg/Path.msg)
    "distancefield/Path": (
        "std_msgs/Header header\nbool closed_path_flag\nint64 insert_n_points\n"
        "int64 filter_path_n_average\ngeometry_msgs/Polygon path\n",
        ("std_msgs/Header", "geometry_msgs/Polygon", "geometry_msgs/Point32")),
    # the thesis library (distancefield/msg/PathEq.msg): a curve as a formula in u
    "distancefield/PathEq": (
        "std_msgs/Header header\nbool closed_path_flag\nfloat64 u_i\nfloat64 u_f\n"
        "string equation\n",
        ("std_msgs/Header",)),
}

#: The checksums of the packaged messages (nav_msgs and mavros_msgs from their ROS 1 releases;
#: distancefield's as catkin computes them from the thesis library's .msg files). The tests
#: check that the generated classes carry them.
MD5 = {
    "nav_msgs/Odometry": "cd5e73d190d741a2f92e81eda573aca7",
    "nav_msgs/Path": "6227e2b7e9cce15051f669a5e197bbf7",
    "mavros_msgs/AttitudeTarget": "456f3af666b22ccd0222ea053a86b548",
    "distancefield/Path": "026f516ae22df547ced3907eab02b321",
    "distancefield/PathEq": "bd9e211d357139299d7e46b2eef52cad",
}


def _full_text(name: str) -> str:
    core, deps = DEFINITIONS[name]
    sep = "=" * 80
    return core + "".join(f"\n{sep}\nMSG: {d}\n{_DEPS[d]}" for d in deps)


@cache
def messages() -> SimpleNamespace:
    """The message classes of the node: the packaged ones and those generated at run time.

    Returns
    -------
    types.SimpleNamespace
        ``Odometry``, ``Path`` (nav_msgs), ``AttitudeTarget`` (mavros_msgs), ``DfPath``,
        ``DfPathEq`` (distancefield), and from Debian's packages ``PoseStamped``, ``Twist``,
        ``Quaternion``, ``PointStamped``, ``Vector3Stamped``, ``Float64``, ``String``,
        ``Float64MultiArray``, ``MultiArrayDimension``, ``Marker``, ``MarkerArray``, ``Point``.

    Raises
    ------
    RosUnavailableError
        When rospy cannot be imported.
    """
    import_rospy()
    import genpy.dynamic
    import geometry_msgs.msg as gm
    import std_msgs.msg as sm
    import visualization_msgs.msg as vm

    gen = {}
    for name in DEFINITIONS:
        classes = genpy.dynamic.generate_dynamic(name, _full_text(name))
        gen[name] = classes[name]
    return SimpleNamespace(
        Odometry=gen["nav_msgs/Odometry"], Path=gen["nav_msgs/Path"],
        AttitudeTarget=gen["mavros_msgs/AttitudeTarget"], DfPath=gen["distancefield/Path"],
        DfPathEq=gen["distancefield/PathEq"],
        PoseStamped=gm.PoseStamped, Twist=gm.Twist, Quaternion=gm.Quaternion,
        PointStamped=gm.PointStamped, Vector3Stamped=gm.Vector3Stamped, Point=gm.Point,
        Point32=gm.Point32, Float64=sm.Float64, String=sm.String,
        Float64MultiArray=sm.Float64MultiArray, MultiArrayDimension=sm.MultiArrayDimension,
        Marker=vm.Marker, MarkerArray=vm.MarkerArray)
