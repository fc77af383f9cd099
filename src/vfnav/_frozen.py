"""Frozen dataclass instances made without their ``__init__``, for the per-step hot paths.

A frozen dataclass's ``__init__`` sets each field with ``object.__setattr__``, about 0.15 us a
field: 2-4 us for the field record and the quadcopter command, as much as the compiled step
that fills them. :func:`new_frozen` fills the instance's ``__dict__`` in one update instead;
the instance is the same (same fields, still frozen), so only callers that pass every field,
already of the right type, use it.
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
