"""The Euclidean distance vector field (thesis Chapter 3) and its gain functions."""

from . import gains
from ._field import FieldRecord, SpeedAssumptionError, VectorField

__all__ = ["VectorField", "FieldRecord", "SpeedAssumptionError", "gains"]

from .augmented import AugmentedField, AugmentedRecord  # noqa: E402

__all__ += ["AugmentedField", "AugmentedRecord"]

from .navigation import (  # noqa: E402
    ContourPass,
    ContourRecord,
    NavigationField,
    NavigationMode,
    NavigationRecord,
    contouring_field,
)

__all__ += ["NavigationField", "NavigationRecord", "NavigationMode", "ContourRecord",
            "ContourPass", "contouring_field"]
