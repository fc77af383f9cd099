"""Bridges between vfnav and outside software (optional extras).

Each adapter lives in its own module and imports its outside package only when a function
needs it, so ``import vfnav.adapters.<name>`` works without the extra; the functions that
need it raise :class:`ImportError` naming the extra to install.

- :mod:`vfnav.adapters.rotorpy`: RotorPy 3.0.0's vehicles as a :mod:`vfnav.sim` model
  (thrust and body rates through ``cmd_ctbr``, or rotor speeds), RotorPy's own
  ``SE3Control`` on a time-parametrized copy of a curve as a baseline policy, and vfnav's
  controller in RotorPy's controller interface (extra ``rotorpy``).

The manipulator of Section 5.3.3 needs no adapter: its kinematics are
:mod:`vfnav.kinematics` (roboticstoolbox-python, the ``arm`` extra, only checks them in the
tests) and its experiment is the scenario ``manipulator-circle``.
"""

__all__: list[str] = []
