"""Frozen dataclass instances made without their ``__init__``, for the per-step hot paths.

A frozen dataclass's ``__init__`` sets each field with ``object.__setattr__``: 0.8-1.5 us
more than one ``__dict__`` update for the field record's 14 fields (measured in two runs),
0.8 us for the quadcopter command's 12, in calls of 5-20 us. :func:`new_frozen` fills the instance's
``__dict__`` in one update instead; the instance is the same (same fields, still frozen), so
only callers that pass every field, already of the right type, use it.
"""

from __future__ import annotations

from typing import Any

__all__ = ["new_frozen"]


def new_frozen(cls: type, names: tuple[str, ...], values: tuple[Any, ...]) -> Any:
    """An instance of the frozen dataclass ``cls`` (not slotted, without ``__post_init__``)
    whose fields ``names`` (all of them, in any order) hold ``values``."""
    obj = object.__new__(cls)
    obj.__dict__.update(zip(names, values, strict=True))
    return obj
