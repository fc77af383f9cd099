"""The numba cache of vfnav is dropped when any of its sources changes."""
from pathlib import Path

from vfnav import _cache_guard


def _package(root: Path) -> Path:
    pkg = root / "pkg"
    (pkg / "sub" / "__pycache__").mkdir(parents=True)
    (pkg / "__pycache__").mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    for d in (pkg / "__pycache__", pkg / "sub" / "__pycache__"):
        (d / "k.f-3.py311.nbi").write_bytes(b"index")
        (d / "k.f-3.py311.1.nbc").write_bytes(b"data")
        (d / "a.cpython-311.pyc").write_bytes(b"pyc")
    return pkg


def _cache_files(pkg: Path) -> list[Path]:
    return sorted([*pkg.rglob("*.nbi"), *pkg.rglob("*.nbc")])


def test_cache_of_changed_sources_is_dropped_and_only_numba_files(tmp_path: Path) -> None:
    pkg = _package(tmp_path)
    assert _cache_guard.refresh(pkg) == 4          # no digest yet: the cache is not trusted
    assert _cache_files(pkg) == []
    assert len(list(pkg.rglob("*.pyc"))) == 2      # Python's own caches are left alone
    (pkg / "sub" / "__pycache__" / "k.f-3.py311.nbi").write_bytes(b"index")
    assert _cache_guard.refresh(pkg) == 0          # same sources: kept
    assert len(_cache_files(pkg)) == 1
    (pkg / "sub" / "b.py").write_text("y = 3\n")   # a dependency in another file changes
    assert _cache_guard.refresh(pkg) == 1
    assert _cache_files(pkg) == []


def test_digest_depends_on_paths_and_contents(tmp_path: Path) -> None:
    pkg = _package(tmp_path)
    d0 = _cache_guard.source_digest(pkg)
    (pkg / "a.py").rename(pkg / "c.py")
    d1 = _cache_guard.source_digest(pkg)
    (pkg / "c.py").write_text("x = 2\n")
    assert len({d0, d1, _cache_guard.source_digest(pkg)}) == 3


def test_read_only_package_is_left_alone(tmp_path: Path, monkeypatch) -> None:
    # (chmod does not stop root, so the refusal of the file system is simulated)
    pkg = _package(tmp_path)

    def refuse(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "unlink", refuse)
    monkeypatch.setattr(Path, "write_text", refuse)
    assert _cache_guard.refresh(pkg) == 0
    assert len(_cache_files(pkg)) == 4
