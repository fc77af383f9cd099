"""The run folder never loses a user's file or a run (through the real ``vfnav`` command)."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from vfnav.scenarios import MARKER, RunFolder, RunFolderError

# A one-second run of a small scenario: enough to write a complete folder quickly.
RUN = ["run", "diffdrive-ellipse", "--duration", "1", "--quiet", "--no-animation", "--no-mcap"]
#: Exit code of a script whose simulation was reached although it must not have been.
SIMULATED = 99
# Runs the command with the simulation replaced by an exit: a refusal must come before it.
_NO_SIM = ("import sys, vfnav.scenarios.runner as r, vfnav.cli as c\n"
           "r.simulate_scenario = lambda *a, **k: sys.exit(99)\n"
           "sys.exit(c.main(sys.argv[1:]))\n")


def _vfnav(*args: str, cwd: Path, simulate: bool = True) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "vfnav.cli"] if simulate else [sys.executable, "-c", _NO_SIM]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_users_file_beside_a_metrics_json_survives(tmp_path: Path) -> None:
    # a folder with a metrics.json that vfnav did not write (no marker) is the user's
    out = tmp_path / "results"
    out.mkdir()
    (out / "metrics.json").write_text("{}")
    (out / "notes.txt").write_text("keep me")
    r = _vfnav(*RUN, "--out", str(out), cwd=tmp_path, simulate=False)
    assert r.returncode == 2 and "vfnav did not write it" in r.stderr
    assert _listing(out) == ["metrics.json", "notes.txt"]
    assert (out / "notes.txt").read_text() == "keep me"


def test_rerun_keeps_the_users_files_and_replaces_only_its_own(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert _vfnav(*RUN, "--out", str(out), cwd=tmp_path).returncode in (0, 1)
    first = json.loads((out / MARKER).read_text())
    assert first["tool"] == "vfnav" and first["scenario"] == "diffdrive-ellipse"
    assert "metrics.json" in first["files"] and "timeseries.npz" in first["files"]
    (out / "notes.txt").write_text("mine")
    (out / "path.png").unlink()                # the user removed a figure of the run
    assert _vfnav(*RUN, "--out", str(out), cwd=tmp_path).returncode in (0, 1)
    assert (out / "notes.txt").read_text() == "mine"
    assert set(first["files"]) <= set(_listing(out))
    assert not [n for n in _listing(out) if n.startswith(".vfnav-partial")]


def test_force_writes_into_a_foreign_folder_and_says_what_it_replaced(tmp_path: Path) -> None:
    out = tmp_path / "mixed"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    (out / "metrics.json").write_text("{}")
    r = _vfnav(*RUN, "--out", str(out), "--force", cwd=tmp_path)
    assert r.returncode in (0, 1), r.stderr
    assert "replaced metrics.json" in r.stderr
    assert (out / "notes.txt").read_text() == "keep me"
    assert json.loads((out / "metrics.json").read_text())["scenario"] == "diffdrive-ellipse"


@pytest.mark.parametrize("out", ["/proc/x", "/sys/x", "/etc/hostname/sub",
                                 "/nonexistent/deep/dir", "file-in-the-way"])
def test_impossible_out_is_refused_before_any_simulation(tmp_path: Path, out: str) -> None:
    (tmp_path / "file-in-the-way").write_text("x")
    r = _vfnav(*RUN, "--out", out, cwd=tmp_path, simulate=False)
    assert r.returncode == 2, (r.returncode, r.stderr)    # 99 would mean it simulated first
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not Path("/nonexistent").exists()


def test_out_dot_in_an_empty_folder(tmp_path: Path) -> None:
    here = tmp_path / "empty"
    here.mkdir()
    r = _vfnav(*RUN, "--out", ".", cwd=here)
    assert r.returncode in (0, 1), r.stderr
    assert "metrics.json" in _listing(here) and MARKER in _listing(here)


def test_run_folder_follows_the_umask(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        folder = RunFolder(tmp_path / "run")
        path = folder.commit(lambda d: (d / "a.txt").write_text("x"), scenario="s")
    finally:
        os.umask(old)
    mode = stat.S_IMODE(path.stat().st_mode)
    assert mode == 0o755                       # not mkdtemp's 0o700
    assert _listing(path) == [MARKER, "a.txt"]


def test_write_failure_at_the_end_keeps_the_data(tmp_path: Path) -> None:
    folder = RunFolder(tmp_path / "run")

    def fail(d: Path) -> None:
        raise OSError(28, "No space left on device")

    def rescue(d: Path) -> None:
        (d / "timeseries.npz").write_bytes(b"data")

    with pytest.raises(RunFolderError, match="kept in") as info:
        folder.commit(fail, scenario="s", rescue=rescue)
    kept = Path(str(info.value).rsplit("kept in ", 1)[1])
    try:
        assert (kept / "timeseries.npz").read_bytes() == b"data"
    finally:
        (kept / "timeseries.npz").unlink()
        kept.rmdir()
    assert _listing(tmp_path) == []           # no half-written run folder, no staging folder
