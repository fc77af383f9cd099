"""Serial-arm kinematics, joint-space target curves and torus helpers (Section 5.3.3, App. B).

The manipulator experiment of Section 5.3.3 is the scenario ``manipulator-circle``: a tool
circle becomes IK samples of a closed joint curve (:func:`joint_space_circle`), a curve on the
torus (:func:`joint_torus_curve`) that :class:`vfnav.control.JointVelocity` follows on
:class:`vfnav.sim.JointArm`; the tool's error is :func:`circle_position_error` and
:func:`tool_axis_error` of the forward kinematics.

Pure numpy: roboticstoolbox-python (the ``arm`` extra) is only used by the tests, to check the
model against an independent implementation.
"""

from vfnav.kinematics.circle import (
    CLOSURE_TOL,
    KR5_CIRCLE_CENTER,
    KR5_CIRCLE_NORMAL,
    KR5_CIRCLE_RADIUS,
    JointCurve,
    circle_pose,
    circle_position_error,
    joint_space_circle,
    joint_torus_curve,
    tool_axis_error,
)
from vfnav.kinematics.serial_arm import (
    IK_ORIENTATION_TOL,
    IK_POSITION_TOL,
    KR5_DH,
    KR5_QLIM,
    IKResult,
    IKStatus,
    SerialArm,
)
from vfnav.kinematics.torus import TWO_PI, torus_difference, wrap_to_pi

__all__ = [
    "CLOSURE_TOL",
    "IK_ORIENTATION_TOL",
    "IK_POSITION_TOL",
    "KR5_CIRCLE_CENTER",
    "KR5_CIRCLE_NORMAL",
    "KR5_CIRCLE_RADIUS",
    "KR5_DH",
    "KR5_QLIM",
    "IKResult",
    "IKStatus",
    "JointCurve",
    "SerialArm",
    "TWO_PI",
    "circle_pose",
    "circle_position_error",
    "joint_space_circle",
    "joint_torus_curve",
    "tool_axis_error",
    "torus_difference",
    "wrap_to_pi",
]
