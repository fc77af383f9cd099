"""The run folder: checked before a simulation starts, written so that nothing is lost.

Rules (the command line follows them; ``--force`` is the ``force`` argument):

- A folder that does not exist is created, but not its parents, except where
  ``create_parents`` says so (the command line's default ``runs/<name>``).
- An empty folder, or one that vfnav wrote (it holds the marker :data:`MARKER`, which lists
  the files of that run), is used. Of an earlier run only the files its marker lists are
  replaced; any other file in the folder (a user's notes) is kept.
- Any other non-empty folder is refused, unless ``force``: then vfnav writes its files into
  it, replacing only files of the same names (they are listed in :attr:`RunFolder.replaced`),
  and deletes nothing else.
- That the folder can be written is checked before the simulation, by creating the hidden
  staging folder the run is written into. The files move into place at the end, the marker
  last, so a run that fails leaves no folder that looks complete.
- If writing still fails at the end, the time series and metrics are saved in a folder of
  the system's temporary folder, which the error names.
- New folders get the permissions of the user's umask.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .records import Outcome, Trace

__all__ = ["MARKER", "RunFolderError", "RunFolder", "write_run_folder", "save_timeseries"]

#: The file that marks a folder written by vfnav: ``{"tool", "version", "scenario",
#: "created", "files"}``.
MARKER = ".vfnav-run.json"


class RunFolderError(OSError):
    """The output folder cannot be used or written; the message says why, in one line."""


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o777 & ~mask


def _marker_files(folder: Path) -> list[str] | None:
    """The files a vfnav run wrote into ``folder`` (None: no readable marker)."""
    try:
        data = json.loads((folder / MARKER).read_text("utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("tool") != "vfnav":
        return None
    files = data.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    # names only: a marker never makes vfnav touch anything outside its folder
    return [f for f in files if f and "/" not in f and "\\" not in f and f not in (".", "..")]


class RunFolder:
    """A checked destination for one run, with its staging folder already created.

    Parameters
    ----------
    out : str or Path
        The run folder.
    force : bool
        Write into a non-empty folder that vfnav did not write (files of the same names are
        replaced, nothing else is deleted).
    create_parents : bool
        Create missing parent folders too.

    Raises
    ------
    RunFolderError
        When the folder cannot be used (a file in the way, a foreign non-empty folder without
        ``force``, a missing parent, no permission to write).
    """

    def __init__(self, out: str | Path, *, force: bool = False,
                 create_parents: bool = False) -> None:
        self.path = Path(out)
        self.replaced: list[str] = []
        self._previous: list[str] = []
        self._exists = self.path.exists()
        path = self.path
        if self._exists:
            if not path.is_dir():
                raise RunFolderError(f"--out {path} exists and is not a folder")
            entries = sorted(p.name for p in path.iterdir())
            ours = _marker_files(path)
            if ours is not None:
                self._previous = ours
            elif entries and not force:
                shown = ", ".join(entries[:5]) + (", ..." if len(entries) > 5 else "")
                raise RunFolderError(
                    f"--out {path} is not empty and vfnav did not write it ({shown}); "
                    "choose another folder, or --force to write into it (files of the same "
                    "names are replaced, nothing else is deleted)")
            stage_parent = path
        else:
            parent = path.absolute().parent
            if parent.exists() and not parent.is_dir():
                raise RunFolderError(f"--out {path}: {parent} is not a folder")
            if not parent.is_dir():
                if not create_parents:
                    raise RunFolderError(f"--out {path}: no such folder {parent} (vfnav "
                                         "creates the run folder, not its parents)")
                try:
                    parent.mkdir(parents=True, exist_ok=True)
                except OSError as exc:
                    raise RunFolderError(f"--out {path}: cannot create {parent} "
                                         f"({exc.strerror or exc})") from None
            stage_parent = parent
        try:
            self._stage = Path(tempfile.mkdtemp(prefix=".vfnav-partial-", dir=stage_parent))
        except OSError as exc:
            raise RunFolderError(f"--out {path}: cannot write in {stage_parent} "
                                 f"({exc.strerror or exc})") from None

    @property
    def stage(self) -> Path:
        """The hidden folder the run's files are written into before they move into place."""
        return self._stage

    def discard(self) -> None:
        """Remove the staging folder (the destination is left as it was)."""
        shutil.rmtree(self._stage, ignore_errors=True)

    def commit(self, write: Callable[[Path], None], *, scenario: str,
               rescue: Callable[[Path], None] | None = None) -> Path:
        """Write the run into the staging folder, then move it into place.

        Parameters
        ----------
        write : callable
            ``write(folder)`` writes every file of the run into ``folder``.
        scenario : str
            The scenario's name, recorded in the marker.
        rescue : callable, optional
            ``rescue(folder)`` writes what must not be lost (the time series and metrics);
            called on a fresh temporary folder when writing fails.

        Returns
        -------
        Path
            The run folder.

        Raises
        ------
        RunFolderError
            When the files cannot be written or moved; the message names the folder where
            ``rescue`` saved the data.
        """
        from .. import __version__

        try:
            write(self._stage)
            files = sorted(p.name for p in self._stage.iterdir())
            marker = {"tool": "vfnav", "version": __version__, "scenario": scenario,
                      "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "files": files}
            (self._stage / MARKER).write_text(json.dumps(marker, indent=1), "utf-8")
            self._move_into_place(files)
        except OSError as exc:
            self.discard()
            kept = ""
            if rescue is not None:
                saved = Path(tempfile.mkdtemp(prefix=f"vfnav-{scenario}-rescued-"))
                try:
                    rescue(saved)
                    kept = f"; the simulated data are kept in {saved}"
                except OSError:
                    shutil.rmtree(saved, ignore_errors=True)
            raise RunFolderError(f"could not write the run folder {self.path} "
                                 f"({exc.strerror or exc}){kept}") from None
        except BaseException:
            self.discard()
            raise
        return self.path

    def _move_into_place(self, files: list[str]) -> None:
        if not self._exists:
            os.chmod(self._stage, _umask_mode())
            os.rename(self._stage, self.path)
            return
        self.replaced = sorted(n for n in files if n not in self._previous
                               and (self.path / n).exists())
        (self.path / MARKER).unlink(missing_ok=True)   # the folder is incomplete from here
        for name in self._previous:                    # the earlier run's files, only them
            old = self.path / name
            if old.is_dir() and not old.is_symlink():
                shutil.rmtree(old)
            elif old.exists() or old.is_symlink():
                old.unlink()
        for name in files:                             # the marker last
            os.replace(self._stage / name, self.path / name)
        os.replace(self._stage / MARKER, self.path / MARKER)
        self._stage.rmdir()


# ------------------------------------------------------------------ writing a run
def save_timeseries(path: Path, traces: list[Trace]) -> None:
    """Write the traces as ``timeseries.npz`` (the layout is in :mod:`vfnav.scenarios.runner`).

    Parameters
    ----------
    path : Path
        The ``.npz`` file.
    traces : list of Trace
        The traces.
    """
    arrays: dict[str, np.ndarray] = {"traces": np.array([tr.label for tr in traces])}
    for tr in traces:
        p = tr.label
        arrays[f"{p}/t"] = tr.t
        arrays[f"{p}/x"] = tr.x
        arrays[f"{p}/position"] = tr.position
        arrays[f"{p}/u"] = tr.u
        arrays[f"{p}/u_command"] = tr.u_command
        arrays[f"{p}/D"] = tr.D
        if tr.D_o is not None:
            arrays[f"{p}/D_o"] = tr.D_o
        for k, v in tr.signals.items():
            arrays[f"{p}/signals/{k}"] = np.asarray(v)
        for k, v in tr.extras.items():
            if isinstance(v, np.ndarray):
                arrays[f"{p}/extras/{k}"] = v
    np.savez_compressed(path, **arrays)


def _write_data(outcome: Outcome, folder: Path) -> None:
    """The files that must never be lost: time series, scenario, metrics (metrics last)."""
    import yaml

    save_timeseries(folder / "timeseries.npz", outcome.traces)
    (folder / "scenario.yaml").write_text(
        yaml.safe_dump(outcome.scenario.model_dump(mode="json", exclude_none=True),
                       sort_keys=False), "utf-8")
    (folder / "metrics.json").write_text(json.dumps(outcome.metrics, indent=2), "utf-8")


def _write_all(outcome: Outcome, folder: Path, animation: bool | None, mcap: bool) -> None:
    from .. import report
    from .animation import save_animation
    from .figures import save_scenario_figures

    scn = outcome.scenario
    figures = save_scenario_figures(outcome, folder, dpi=scn.outputs.dpi)
    anim = scn.outputs.animation if animation is None else animation
    gif = None
    if anim:
        gif = save_animation(outcome, folder / "animation.gif", frames=scn.outputs.frames)
    report.write_report(outcome, folder, figures=figures, animation=gif)
    _write_data(outcome, folder)
    if mcap:
        from ..adapters.mcap import write_run_log

        write_run_log(folder, metrics=outcome.metrics)


def write_run_folder(outcome: Outcome, out: str | Path | RunFolder, *,
                     animation: bool | None = None, mcap: bool = True,
                     force: bool = False) -> Path:
    """Write the run folder of an outcome (rules in :mod:`vfnav.scenarios.run_folder`).

    Parameters
    ----------
    outcome : Outcome
        From :func:`simulate_scenario`.
    out : str, Path or RunFolder
        The folder, or a destination already checked with :class:`RunFolder`.
    animation : bool, optional
        Override ``outputs.animation``.
    mcap : bool
        Write ``run.mcap``, the run as an MCAP log (:mod:`vfnav.adapters.mcap`).
    force : bool
        Write into a non-empty folder that vfnav did not write (see :class:`RunFolder`).

    Returns
    -------
    Path
        The folder.
    """
    folder = out if isinstance(out, RunFolder) else RunFolder(out, force=force)
    return folder.commit(lambda d: _write_all(outcome, d, animation, mcap),
                         scenario=outcome.scenario.name,
                         rescue=lambda d: _write_data(outcome, d))
