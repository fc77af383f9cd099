"""Bridges between vfnav and outside software (optional extras).

Each adapter lives in its own module and imports its outside package only when a function
needs it, so ``import vfnav.adapters.<name>`` works without the extra; the functions that
need it raise :class:`ImportError` naming the extra to install.

- :mod:`vfnav.adapters.rotorpy`: vfnav's quadcopter controller as a RotorPy 3.0.0 controller
  (``cmd_ctbr``), flights of RotorPy's vehicles with and without wind, and RotorPy's own
  ``SE3Control`` on a time-parametrized copy of the same curve as a baseline (extra
  ``rotorpy``).
- :mod:`vfnav.adapters.arm`: the manipulator showcase of Section 5.3.3: a tool circle turned
  into a closed joint-space curve on the torus, followed from ``q = 0`` (core only; the
  ``arm`` extra, roboticstoolbox-python, is used by the tests to check the kinematics).
"""

__all__: list[str] = []
