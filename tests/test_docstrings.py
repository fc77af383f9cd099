"""Every public function, class and method documents each of its parameters (numpydoc).

The oracle is the signature itself: each parameter in ``inspect.signature`` must appear in the
docstring's ``Parameters`` section (or ``Attributes`` for dataclass records, whose fields are
their constructor's parameters).
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import inspect
import pkgutil
import re
from typing import Protocol

import pytest

import vfnav

_SKIP_PARAMS = {"self", "cls", "args", "kwargs"}
_SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}\s*$", re.MULTILINE)


def _public_modules():
    names = ["vfnav"]
    for info in pkgutil.walk_packages(vfnav.__path__, "vfnav."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts[1:]) and not info.ispkg:
            # private modules are reached through the public names they export
            continue
        names.append(info.name)
    mods = []
    for name in names:
        try:
            mods.append(importlib.import_module(name))
        except ImportError as exc:  # an optional extra that is not installed
            print(f"skipping {name}: {exc}")
    return mods


def _documented(doc: str) -> set[str]:
    """Parameter names listed in the Parameters / Attributes / Other Parameters sections."""
    names: set[str] = set()
    doc = inspect.cleandoc(doc)
    heads = list(_SECTION.finditer(doc))
    for i, m in enumerate(heads):
        if m.group(1) not in ("Parameters", "Attributes", "Other Parameters"):
            continue
        end = heads[i + 1].start() if i + 1 < len(heads) else len(doc)
        for line in doc[m.end():end].splitlines():
            if line and not line.startswith(" ") and ":" in line or (
                    line and not line.startswith(" ") and re.match(r"^[\w*, ]+$", line)):
                for part in line.split(":")[0].split(","):
                    names.add(part.strip().lstrip("*"))
    return names


def _public_objects():
    seen = set()
    for mod in _public_modules():
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name, None)
            if obj is None or id(obj) in seen or inspect.ismodule(obj):
                continue
            if not getattr(obj, "__module__", "").startswith("vfnav"):
                continue
            seen.add(id(obj))
            yield f"{obj.__module__}.{name}", obj
            if inspect.isclass(obj):
                for mname, member in vars(obj).items():
                    if mname.startswith("_") and mname not in ("__call__",):
                        continue
                    if isinstance(member, staticmethod | classmethod):
                        member = member.__func__
                    if inspect.isfunction(member):
                        yield f"{obj.__module__}.{name}.{mname}", member


def _cases():
    out = []
    for qual, obj in _public_objects():
        if inspect.isclass(obj) and (issubclass(obj, enum.Enum) or Protocol in obj.__mro__
                                     or issubclass(obj, BaseException)):
            continue
        if inspect.isclass(obj):
            target, doc = obj.__init__, obj.__doc__ or ""
            if target is object.__init__:
                continue
            if dataclasses.is_dataclass(obj):
                target = obj
        else:
            # An override without a docstring inherits its protocol's (inspect.getdoc).
            target, doc = obj, inspect.getdoc(obj) or ""
        try:
            sig = inspect.signature(target)
        except (TypeError, ValueError):
            continue
        params = [p for p in sig.parameters if p not in _SKIP_PARAMS]
        out.append((qual, params, doc))
    return out


CASES = _cases()


def test_public_api_is_found():
    # The walk must see the core names, or the check below would pass vacuously.
    quals = {q for q, _, _ in CASES}
    for name in ("vfnav.field._field.VectorField", "vfnav.curves._parametric.Parametric"):
        assert name in quals


@pytest.mark.parametrize("qual,params,doc", CASES, ids=[c[0] for c in CASES])
def test_parameters_documented(qual, params, doc):
    assert doc.strip(), f"{qual} has no docstring"
    missing = [p for p in params if p not in _documented(doc)]
    assert not missing, f"{qual}: undocumented parameter(s) {missing}"
