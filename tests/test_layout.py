"""The dependency direction of the fixed layout: protocol imports nothing of ours;
host and virtual_axes import protocol and never each other. Inside host/, the layers
configuration → transport → devices → executor → study → cli point one way, with planning,
optimise, recording and fitting beside them (docs/architecture.md), and no module imports a
private (``_name``) module or name of another sub-package.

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

#: The layers inside host/, bottom first: each may import the ones below it.
HOST_STACK = ("configuration", "transport", "devices", "executor", "study", "cli")
#: What each sub-package of host/ may import (besides protocol/ and host's own top-level
#: modules: ``errors``, the version in ``__init__``). The packages beside the stack (planning
#: with its optimisers, recording, fitting) use only the configuration layer and each other,
#: never transport, devices or the executor; the executor and everything above use them.
HOST_ALLOWED: dict[str, set[str]] = {
    "configuration": set(),
    "transport": {"configuration"},
    "devices": {"configuration", "transport"},
    "optimise": {"configuration"},
    "planning": {"configuration", "optimise"},
    "recording": {"configuration"},
    "fitting": {"configuration", "planning", "optimise"},
    "executor": {"configuration", "transport", "devices", "optimise", "planning", "recording",
                 "fitting"},
    "study": {"configuration", "transport", "devices", "optimise", "planning", "recording",
              "fitting", "executor"},
    "cli": {"configuration", "transport", "devices", "optimise", "planning", "recording",
            "fitting", "executor", "study"},
}
#: host's own top-level modules, importable from every layer (``__main__`` only runs the CLI).
HOST_TOP = {"errors", "__init__", "__main__"}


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


def _our_imports(path: Path) -> list[tuple[str, str | None]]:
    """Every import of ours as (module, imported name or None), e.g.
    ``("dockctl.host.planning.kinematics", "forward")``, ``("dockctl.host.cli", None)``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out: list[tuple[str, str | None]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(alias.name, None) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out += [(node.module, alias.name) for alias in node.names]
    return [(m, n) for m, n in out if m == "dockctl" or m.startswith("dockctl.")]


def _target(module: str, name: str | None, root: Path) -> list[str]:
    """The dotted path an import reaches: a sub-module named in ``from`` counts as a part."""
    parts = module.split(".")
    if name is not None and (root.joinpath(*parts[1:], name).is_dir()
                             or root.joinpath(*parts[1:], f"{name}.py").is_file()):
        parts.append(name)
    return parts


def _host_package(path: Path) -> str:
    """The sub-package of host/ a file belongs to (its module name for top-level files)."""
    rel = path.relative_to(ROOT / "host").parts
    return rel[0] if len(rel) > 1 else rel[0].removesuffix(".py")


def host_edge_errors(path: Path, package: str, root: Path = ROOT) -> list[str]:
    """What is wrong with the imports of one host/ file that belongs to ``package``."""
    bad = []
    for module, name in _our_imports(path):
        parts = _target(module, name, root)
        if parts[:2] != ["dockctl", "host"] or len(parts) < 3:
            continue
        dep = parts[2]
        if dep in HOST_TOP or dep == package or package in HOST_TOP - {"__main__"}:
            continue
        if package == "__main__" and dep == "cli":
            continue
        if dep not in HOST_ALLOWED.get(package, set()):
            bad.append(f"{path.relative_to(root)} imports {'.'.join(parts[2:])} "
                       f"({package} may not import {dep})")
    return bad


def private_import_errors(path: Path, root: Path = ROOT) -> list[str]:
    """Imports of a private module or name (``_x``) that belongs to another sub-package."""
    rel = path.relative_to(root).parts
    own = ["dockctl", *rel[:2]] if rel[0] == "host" and len(rel) > 2 else ["dockctl", rel[0]]
    bad = []
    for module, name in _our_imports(path):
        parts = _target(module, name, root)
        dotted = [*parts, name] if name is not None and parts[-1] != name else parts
        private = [p for p in dotted[2:] if p.startswith("_") and not p.startswith("__")]
        if private and dotted[:len(own)] != own:
            bad.append(f"{path.relative_to(root)} imports {'.'.join(dotted)} (private to "
                       f"{'.'.join(dotted[:dotted.index(private[0])])})")
    return bad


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


HOST_PACKAGES = sorted(p.name for p in (ROOT / "host").iterdir()
                       if (p / "__init__.py").is_file())


def test_every_host_package_has_a_layer() -> None:
    assert set(HOST_PACKAGES) == set(HOST_ALLOWED)
    assert set(HOST_STACK) <= set(HOST_ALLOWED)


def test_host_layers_point_one_way() -> None:
    """The allowed edges have no cycle, and the stack's lower layers never reach up."""
    def reaches(a: str, b: str, seen: frozenset[str] = frozenset()) -> bool:
        return any(d == b or (d not in seen and reaches(d, b, seen | {d}))
                   for d in HOST_ALLOWED[a])
    assert not [p for p in HOST_ALLOWED if reaches(p, p)]
    for i, lower in enumerate(HOST_STACK):
        for higher in HOST_STACK[i + 1:]:
            assert not reaches(lower, higher), f"{lower} may reach {higher}"
            assert lower in HOST_ALLOWED[higher]


@pytest.mark.parametrize("package", HOST_PACKAGES)
def test_host_import_edges(package: str) -> None:
    bad = [e for p in sorted((ROOT / "host" / package).rglob("*.py"))
           for e in host_edge_errors(p, package)]
    assert not bad, "; ".join(bad)


def test_host_top_level_modules() -> None:
    bad = [e for p in sorted((ROOT / "host").glob("*.py"))
           for e in host_edge_errors(p, _host_package(p))]
    assert not bad, "; ".join(bad)


def test_no_private_imports_across_packages() -> None:
    dirs = ["host", "protocol", "virtual_axes"]
    bad = [e for d in dirs for p in sorted((ROOT / d).rglob("*.py"))
           for e in private_import_errors(p)]
    assert not bad, "; ".join(bad)


def test_layer_walker_sees_upward_and_private_imports(tmp_path: Path) -> None:
    """The checks above fail on a wrong edge (checked on files outside the tree)."""
    fake = tmp_path / "host" / "devices" / "x.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("from dockctl.host.executor.config import MachineConfig\n"
                    "from dockctl.host.executor import config\n"
                    "import dockctl.host.cli.main\n"
                    "from dockctl.host.transport.bus_clock import wall_time_s\n"
                    "from dockctl.host.errors import BusError\n"
                    "from dockctl.host.devices._own import helper\n"
                    "from dockctl.host.planning._yaml import Section\n"
                    "from dockctl.host.cli.plan import _float\n"
                    "from dockctl.protocol import _private\n")
    edges = host_edge_errors(fake, "devices", tmp_path)
    private = private_import_errors(fake, tmp_path)
    assert [e.split(" imports ")[1].split(" ")[0] for e in edges] == \
        ["executor.config", "executor", "cli.main", "planning._yaml", "cli.plan"]
    assert [e.split(" imports ")[1].split(" ")[0] for e in private] == \
        ["dockctl.host.planning._yaml.Section", "dockctl.host.cli.plan._float",
         "dockctl.protocol._private"]
