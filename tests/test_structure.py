"""Structure of the source tree: packages read each other's objects through public names only,
and numba is a core dependency.

The rule (architecture.md, "Rules of the house"): no ``_private`` attribute of another
package's object is read from outside that package. It is checked on the syntax tree of every
module under ``src/vfnav``:

* A *package* is a subpackage of ``vfnav`` (``curves``, ``field``, ...) or a top-level module
  (``rotations``, ``_validation``).
* The private attributes a package *defines* are the single-underscore names its classes
  define: assigned as ``self._x = ...`` or ``cls._x = ...`` in a class, or defined in a class
  body (``def _x``, properties, class attributes).
* A *violation* is an attribute access ``obj._x`` (read or write) on anything but ``self`` or
  ``cls`` where a package other than the reader's defines ``_x``; or ``getattr``, ``setattr``
  or ``hasattr`` of such a name given as a string. A name that the reader's own package defines
  as well still counts (the check cannot tell whose object ``obj`` is, so it errs on the strict
  side).

Module attributes such as ``_segments.closest`` (a private module's function, called by the
compiled kernels of another package) are not object state and are not checked here.

The oracle is the syntax tree itself; :func:`test_the_rule_catches_private_reads` shows that
the check finds reads such as ``curve._lengths`` of another package's object.
"""

from __future__ import annotations

import ast
import pathlib
import tomllib
from collections import defaultdict

ROOT = pathlib.Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "vfnav"


def _package(path: pathlib.Path) -> str:
    parts = path.relative_to(SRC).parts
    return parts[0] if len(parts) > 1 else parts[0].removesuffix(".py")


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _defined(trees: dict[pathlib.Path, ast.Module]) -> dict[str, set[str]]:
    """Private attribute name -> the packages whose classes define it."""
    out: dict[str, set[str]] = defaultdict(set)
    for path, tree in trees.items():
        pkg = _package(path)
        for cls in (n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)):
            for stmt in cls.body:
                targets: list[ast.expr] = []
                if isinstance(stmt, ast.FunctionDef | ast.AsyncFunctionDef) and _private(
                        stmt.name):
                    out[stmt.name].add(pkg)
                elif isinstance(stmt, ast.Assign):
                    targets = stmt.targets
                elif isinstance(stmt, ast.AnnAssign):
                    targets = [stmt.target]
                for tg in targets:
                    if isinstance(tg, ast.Name) and _private(tg.id):
                        out[tg.id].add(pkg)
            for node in ast.walk(cls):
                if (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store)
                        and isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")
                        and _private(node.attr)):
                    out[node.attr].add(pkg)
    return out


def _violations(tree: ast.Module, pkg: str, defined: dict[str, set[str]], where: str
                ) -> list[str]:
    found = []
    for node in ast.walk(tree):
        name = None
        if isinstance(node, ast.Attribute) and _private(node.attr):
            if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
                continue
            name = node.attr
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
              and node.func.id in ("getattr", "setattr", "hasattr") and len(node.args) > 1
              and isinstance(node.args[1], ast.Constant) and isinstance(node.args[1].value, str)
              and _private(node.args[1].value)):
            name = node.args[1].value
        if name is not None and defined.get(name, set()) - {pkg}:
            owners = ", ".join(sorted(defined[name] - {pkg}))
            found.append(f"{where}:{node.lineno}: `{name}` (private state of {owners})")
    return found


def _trees() -> dict[pathlib.Path, ast.Module]:
    return {p: ast.parse(p.read_text(), str(p)) for p in sorted(SRC.rglob("*.py"))}


def test_no_private_attribute_of_another_package_is_read():
    trees = _trees()
    defined = _defined(trees)
    # The check is meaningful: the curves define private state that others could read.
    assert {"_lengths", "_cum", "_directions", "_index"} <= {
        k for k, v in defined.items() if "curves" in v}
    found = []
    for path, tree in trees.items():
        found += _violations(tree, _package(path), defined, str(path.relative_to(ROOT)))
    assert not found, "private attributes read across packages:\n" + "\n".join(found)


def test_the_rule_catches_private_reads():
    defined = _defined(_trees())
    source = (
        "def f(self, curve, field):\n"
        "    a = curve._lengths + self.curve._cum\n"           # two reads of curve state
        "    b = getattr(curve, '_directions', None)\n"        # a read through getattr
        "    return self._lengths, field.speed\n")             # own state, public name: fine
    found = _violations(ast.parse(source), "field", defined, "snippet")
    assert len(found) == 3, found
    # Inside the package that defines them, the same reads are allowed.
    assert _violations(ast.parse(source), "curves", defined, "snippet") == []


def test_numba_is_a_core_dependency():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = [d.split(">")[0].split("=")[0].split("<")[0].strip() for d in project["dependencies"]]
    assert "numba" in core
    extras = project.get("optional-dependencies", {})
    assert "fast" not in extras
    assert not any(d.startswith("numba") for deps in extras.values() for d in deps)
