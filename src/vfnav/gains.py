"""The gain functions G(D) of the field (3.30), importable as ``vfnav.gains``.

The same objects as :mod:`vfnav.field.gains`, where they are defined.
"""

from .field.gains import *  # noqa: F403
from .field.gains import __all__  # noqa: F401
