"""Controllers that turn a vector field into robot commands (thesis Chapters 4 and 5).

Each controller is a small class holding its gains; calling it gives the command and the
field record, and ``.policy()`` adapts it to :func:`vfnav.sim.simulate`.

A state input (time, position, velocity, pose, attitude, joint vector) holding a NaN or an
infinity is refused with a ValueError naming the argument, before any work: no controller ever
returns a non-finite command from a non-finite state. (The batched
:meth:`Quadcopter.commands` of :mod:`vfnav.sim.batch` marks such a row NaN instead, so that
one diverged robot does not stop the others.)
"""

from ._guidance import Guidance, acceleration_reference
from .ground import DifferentialDrive, SkidSteer, feedback_linearization
from .integrators import DoubleIntegrator, SingleIntegrator
from .manipulator import JointVelocity
from .quadcopter import Quadcopter, QuadcopterCommand, heading_along_field, reference_attitude
from .tracker import TrajectoryTracker

__all__ = [
    "Guidance", "acceleration_reference", "SingleIntegrator", "DoubleIntegrator", "Quadcopter",
    "QuadcopterCommand", "heading_along_field", "reference_attitude", "DifferentialDrive",
    "SkidSteer", "feedback_linearization", "JointVelocity", "TrajectoryTracker",
]

from .augmented import AugmentedMemory, AugmentedSingleIntegrator  # noqa: E402

__all__ += ["AugmentedSingleIntegrator", "AugmentedMemory"]
