"""Serial-arm kinematics, joint-space target curves and torus helpers (Section 5.3.3, App. B).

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
    joint_space_circle,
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
    "joint_space_circle",
    "torus_difference",
    "wrap_to_pi",
]
