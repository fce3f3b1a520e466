"""The dependency direction of the fixed layout: protocol imports nothing of ours;
host and virtual_axes import protocol and never each other.

Installed, the three folders are the sub-packages ``dockctl.host``, ``dockctl.protocol`` and
``dockctl.virtual_axes`` (``pyproject.toml`` maps them with ``package-dir``): every import of
ours is spelled with the ``dockctl.`` prefix, never by the bare folder name."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = {"host", "protocol", "virtual_axes"}
DATA = {"configs"}  # package data only (dockctl.configs), no code
ALLOWED = {"protocol": set(), "host": {"protocol"}, "virtual_axes": {"protocol"}}


def _imports(path: Path) -> tuple[set[str], set[str]]:
    """(our packages imported as ``dockctl.X``, bare top-level names of ours imported)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "dockctl":
                names += [f"dockctl.{alias.name}" for alias in node.names]
            else:
                names.append(node.module)
    ours = {n.split(".")[1] for n in names if n.startswith("dockctl.")} & OURS
    bare = {n.split(".")[0] for n in names} & OURS
    return ours, bare


def _python_files() -> list[Path]:
    dirs = ["host", "protocol", "virtual_axes", "tests", "benchmarks", "docs"]
    return sorted(p for d in dirs for p in (ROOT / d).rglob("*.py"))


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_import_edges(package: str) -> None:
    bad = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for dep in _imports(path)[0] - {package} - ALLOWED[package]:
            bad.append(f"{path.relative_to(ROOT)} imports {dep}")
    assert not bad, "; ".join(bad)


def test_no_bare_package_names() -> None:
    """``import host`` works only from a checkout (and collides with PyPI's ``protocol``)."""
    bad = [f"{p.relative_to(ROOT)} imports {', '.join(sorted(_imports(p)[1]))}"
           for p in _python_files() if _imports(p)[1]]
    assert not bad, "; ".join(bad)


def test_every_package_is_installed() -> None:
    """Each folder with an ``__init__.py`` is listed in pyproject.toml, under its dockctl name."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]
    listed = set(config["setuptools"]["packages"])
    found = {"dockctl." + ".".join(p.parent.relative_to(ROOT).parts)
             for top in OURS | DATA for p in (ROOT / top).rglob("__init__.py")}
    assert found == listed
    assert config["setuptools"]["package-dir"] == {f"dockctl.{t}": t for t in OURS | DATA}


def test_walker_sees_a_wrong_edge(tmp_path: Path) -> None:
    bad = tmp_path / "x.py"
    bad.write_text("import dockctl.virtual_axes.drive\nfrom dockctl.host.cli import main\n"
                   "from dockctl import protocol\nimport host\n")
    assert _imports(bad) == ({"virtual_axes", "host", "protocol"}, {"host"})
