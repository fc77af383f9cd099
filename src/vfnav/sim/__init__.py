"""Robot models, bounded disturbances and a fixed-step simulator with a zero-order-hold controller.

Models (state / input layouts in each docstring): :class:`SingleIntegrator`,
:class:`DoubleIntegrator`, :class:`Quadcopter` (4.1), :class:`Unicycle`, :class:`SkidSteer` (5.9),
:class:`JointArm`. Disturbances live in :mod:`vfnav.sim.disturbances`. :func:`simulate` runs a
policy ``policy(t, x, memory) -> Step`` against a model and returns a :class:`SimResult`; a
:class:`Measurement` makes the policy see a sampled pose stream with an estimated velocity.
"""

from vfnav.sim import disturbances
from vfnav.sim._types import Model, ModelBase, Policy, SimResult, Step, StopReason, rk4_step
from vfnav.sim.disturbances import Constant, PerChannel, RandomBounded, WorstCase
from vfnav.sim.models import (
    DoubleIntegrator,
    JointArm,
    Quadcopter,
    SingleIntegrator,
    SkidSteer,
    Unicycle,
    control_point,
    skid_steer_body_velocity,
    skid_steer_wheel_speeds,
)
from vfnav.sim.sensing import Measurement
from vfnav.sim.simulate import MAX_LOG_BYTES, MAX_STEPS, simulate

__all__ = [
    "Model",
    "ModelBase",
    "Policy",
    "SimResult",
    "Step",
    "StopReason",
    "rk4_step",
    "simulate",
    "Measurement",
    "MAX_STEPS",
    "MAX_LOG_BYTES",
    "SingleIntegrator",
    "DoubleIntegrator",
    "Quadcopter",
    "Unicycle",
    "SkidSteer",
    "JointArm",
    "skid_steer_wheel_speeds",
    "skid_steer_body_velocity",
    "control_point",
    "disturbances",
    "Constant",
    "RandomBounded",
    "WorstCase",
    "PerChannel",
]
