"""Test-session settings: matplotlib's cache in a folder of the session, removed at its end.

Subprocesses started by tests (the ``vfnav`` command) inherit the variable.
"""

from __future__ import annotations

import os
import shutil
import tempfile

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")  # no display on CI machines
_MPL_DIR = None
if "MPLCONFIGDIR" not in os.environ:
    _MPL_DIR = tempfile.mkdtemp(prefix="vfnav-mpl-")
    os.environ["MPLCONFIGDIR"] = _MPL_DIR


def pytest_unconfigure(config: pytest.Config) -> None:
    if _MPL_DIR is not None:
        shutil.rmtree(_MPL_DIR, ignore_errors=True)
