"""The ``vfnav`` command line: list, show, field, run, help and exit codes."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from vfnav import scenarios
from vfnav.cli import main


def _image_is_drawn(path: Path, min_fraction: float = 0.01) -> bool:
    """A PNG with at least ``min_fraction`` of its pixels not background (not near-white)."""
    from PIL import Image

    a = np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)
    drawn = np.any(a < 235, axis=-1)
    return bool(drawn.mean() > min_fraction)


def test_list_prints_one_line_per_scenario(capsys: pytest.CaptureFixture) -> None:
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == scenarios.names()
    assert all(re.search(r"\d\.\d", ln) for ln in lines)   # each names its thesis section


def test_show_prints_yaml_that_parses_back(capsys: pytest.CaptureFixture) -> None:
    assert main(["show", "quad-knot"]) == 0
    text = capsys.readouterr().out
    assert "# Rezende (2022)" in text                # comments kept, to copy and edit
    assert scenarios.parse(yaml.safe_load(text)) == scenarios.load("quad-knot")


def test_show_unknown_name_exits_2(capsys: pytest.CaptureFixture) -> None:
    assert main(["show", "nope"]) == 2
    assert "unknown scenario 'nope'" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [[], ["run"], ["list"], ["show"], ["field"]])
def test_help_everywhere_with_examples(argv: list[str], capsys: pytest.CaptureFixture) -> None:
    assert main([*argv, "--help"]) == 0
    out = capsys.readouterr().out
    assert "usage: vfnav" in out
    assert "example" in out


def test_bad_arguments_exit_2(capsys: pytest.CaptureFixture) -> None:
    assert main(["run", "quad-knot", "--duration", "-3"]) == 2
    assert "must be > 0" in capsys.readouterr().err
    assert main(["fly"]) == 2


def test_field_2d_shows_arrows_and_singular_set(tmp_path: Path,
                                                capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "ellipse.png"
    assert main(["field", "ellipse-singular", "--out", str(out)]) == 0
    assert out.is_file() and _image_is_drawn(out)
    from PIL import Image

    a = np.asarray(Image.open(out).convert("RGB"), dtype=np.int16)
    green = (a[..., 1] > 100) & (a[..., 0] < 90) & (a[..., 2] < 90)
    assert green.sum() > 50                       # the singular set is drawn in green


def test_field_3d_and_run_choice(tmp_path: Path) -> None:
    out = tmp_path / "knot.png"
    assert main(["field", "quad-knot", "--out", str(out)]) == 0
    assert _image_is_drawn(out)
    out2 = tmp_path / "g.png"
    assert main(["field", "integrator-letters", "--run", "letter-g", "--out", str(out2)]) == 0
    assert _image_is_drawn(out2)
    assert main(["field", "integrator-letters", "--run", "letter-z", "--out", str(out2)]) == 2


def test_run_default_scenario_writes_a_complete_folder(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "quick"
    assert main(["run", "--out", str(out), "--duration", "4"]) == 0
    captured = capsys.readouterr()
    assert "sim s" in captured.err                # the progress bar went to stderr
    assert "report:" in captured.out
    m = json.loads((out / "metrics.json").read_text())
    assert m["scenario"] == scenarios.DEFAULT_SCENARIO
    for name in ("report.html", "timeseries.npz", "scenario.yaml", "animation.gif"):
        assert (out / name).is_file(), name
    from PIL import Image

    gif = Image.open(out / "animation.gif")
    # ~100 frames, large enough to read (530 x 440 px) and still small
    assert 50 <= gif.n_frames <= 120 and 450 <= max(gif.size) <= 800
    assert (out / "animation.gif").stat().st_size < 4_000_000
    for fig in scenarios.load(scenarios.DEFAULT_SCENARIO).outputs.figures:
        assert _image_is_drawn(out / f"{fig}.png"), fig


def test_console_entry_point_exit_codes(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    env = dict(os.environ)
    r = subprocess.run([sys.executable, "-m", "vfnav.cli", "run", str(bad)], capture_output=True,
                       text=True, env=env, cwd=tmp_path, timeout=120)
    assert r.returncode == 2
    assert "curve: missing (required)" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "vfnav.cli", "list"], capture_output=True,
                       text=True, env=env, timeout=120)
    assert r.returncode == 0 and "quad-knot" in r.stdout


@pytest.mark.parametrize("time_end,expected", [
    (60.0, "(60 s simulated in 2.0 s)"),          # ran its whole duration
    (15.7, "(15.7 of 60 s simulated in 2.0 s)"),   # stopped at the end of its open curve
    (None, "(60 s simulated in 2.0 s)"),           # no rows: the duration asked for
])
def test_summary_says_how_much_was_simulated(time_end, expected,
                                             capsys: pytest.CaptureFixture) -> None:
    from types import SimpleNamespace

    from vfnav.cli import _summary

    metrics = {"scenario": "s", "status": "ok", "duration": 60.0, "wall_time": 2.0,
               "time_end": time_end, "checks": {}}
    _summary(SimpleNamespace(metrics=metrics), Path("."))
    assert expected in capsys.readouterr().out.splitlines()[0]
