"""Every module the package exports by name imports as a module, and is the one exported."""

from __future__ import annotations

import importlib
import types

import pytest

import vfnav

PUBLIC_MODULES = [name for name in vfnav.__all__
                  if isinstance(getattr(vfnav, name), types.ModuleType)]
SUBPACKAGES = ["adapters", "bounds", "control", "curves", "field", "gains", "kinematics",
               "obstacles", "plotting", "report", "rotations", "scenarios", "sim"]


def test_the_exported_modules_are_listed() -> None:
    # the list below must not silently shrink: gains, curves and bounds are exported today
    assert {"curves", "gains", "bounds"} <= set(PUBLIC_MODULES)


@pytest.mark.parametrize("name", sorted(set(PUBLIC_MODULES) | set(SUBPACKAGES)))
def test_public_module_imports_as_a_module(name: str) -> None:
    mod = importlib.import_module(f"vfnav.{name}")
    assert isinstance(mod, types.ModuleType)
    if name in PUBLIC_MODULES:
        exported = getattr(vfnav, name)
        # the same public names, bound to the same objects, whichever way it was imported
        for attr in getattr(exported, "__all__", []):
            assert getattr(mod, attr) is getattr(exported, attr)
