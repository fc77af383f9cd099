"""The HTML report: self-contained (no network), and its 3D view renders in headless Chromium.

The Chromium test takes a screenshot of report.html opened from disk, with the background
networking of Chromium switched off, and checks that the 3D view drew the curve (dark pixels)
and the trajectory (red pixels). It skips, saying why, when Chromium is not installed.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from vfnav import scenarios

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium"
                                        if Path("/usr/bin/chromium").exists() else None)
#: Chromium flags for a closed network (shared/design/integrations.md).
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars"]


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report") / "run"
    scn = scenarios.load("diffdrive-ellipse")
    scenarios.run_scenario(scn, out, duration=8.0, animation=False)
    return out / "report.html"


def test_report_is_self_contained(report: Path) -> None:
    text = report.read_text()
    # nothing fetched from anywhere: no remote scripts, styles, images or fonts
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", text)
    assert "@import" not in text and "url(http" not in text
    for src in re.findall(r"""src=['"]([^'"]+)['"]""", text):
        assert (report.parent / src).is_file(), src
    assert "id='viewer'" in text and "viewer-data" in text
    assert "timeseries.npz" in text            # the layout of the time series is documented


def _chromium(args: list[str], profile: Path, timeout: float = 90.0
              ) -> subprocess.CompletedProcess:
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (/usr/bin/chromium); "
                    "install it with `apt-get install chromium` to render the report")
def test_report_3d_view_renders_offline(report: Path, tmp_path: Path) -> None:
    url = report.resolve().as_uri()
    dom = _chromium(["--virtual-time-budget=5000", "--dump-dom", url], tmp_path / "p1")
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert 'data-viewer="ready"' in dom.stdout        # the viewer's script ran to the end
    shot = tmp_path / "shot.png"
    r = _chromium(["--virtual-time-budget=5000", "--window-size=1200,900",
                   f"--screenshot={shot}", url], tmp_path / "p2")
    assert r.returncode == 0 and shot.is_file(), r.stderr[-2000:]
    from PIL import Image

    a = np.asarray(Image.open(shot).convert("RGB"), dtype=np.int16)
    assert a.std() > 10, "blank screenshot"
    # The 3D view is the first section under the header: look at that band only.
    band = a[80:700]
    red = (band[..., 0] > 170) & (band[..., 1] < 90) & (band[..., 2] < 90)
    dark = np.all(band < 60, axis=-1)
    assert red.sum() > 150, f"trajectory not drawn ({red.sum()} red pixels)"
    assert dark.sum() > 300, f"curve not drawn ({dark.sum()} dark pixels)"
