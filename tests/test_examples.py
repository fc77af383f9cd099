"""The scripts in examples/ run and fail loudly: each asserts its own claim and must exit 0."""

import pathlib
import subprocess
import sys

import pytest

EXAMPLES = sorted((pathlib.Path(__file__).parent.parent / "examples").glob("*.py"))


def test_examples_exist():
    # Otherwise the parametrized test below would pass vacuously.
    assert len(EXAMPLES) >= 2
    assert QUICK <= {p.name for p in EXAMPLES}


#: Examples the default set runs; the others (longer simulations) are in the ``slow`` set.
QUICK = {"field_basics.py"}


@pytest.mark.parametrize("path", [p if p.name in QUICK else pytest.param(
    p, marks=pytest.mark.slow) for p in EXAMPLES], ids=[p.name for p in EXAMPLES])
def test_example_runs(path):
    done = subprocess.run([sys.executable, str(path)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
