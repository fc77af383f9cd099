"""vfnav: robot navigation with Euclidean distance vector fields.

An implementation of the guidance and control strategies of A. M. C. Rezende, "Vector field
based guidance and control strategies for robot navigation" (PhD thesis, UFMG, 2022):
curves in n dimensions and their exact closest points, the normalized vector field for static
and time-varying curves, its extensions, controllers for real robot types, and simulators.
"""

from pathlib import Path as _Path

from . import _cache_guard

_cache_guard.refresh(_Path(__file__).parent)   # before any cached kernel loads

from . import bounds, curves, gains  # noqa: E402
from .field import FieldRecord, SpeedAssumptionError, VectorField  # noqa: E402

__version__ = "0.1.0"

__all__ = ["curves", "gains", "bounds", "VectorField", "FieldRecord", "SpeedAssumptionError",
           "__version__"]
