"""Config lookup: one function finds every configuration file dockctl reads.

Lookup order, the same for the mechanism, the machine, the virtual drives and the scenarios:

1. the file named on the command line (or by another config file, e.g. a scenario's
   ``mechanism:``), as given;
2. ``./configs/<name>`` in the working directory (the folder ``dockctl config init`` writes);
3. the packaged default, shipped as package data of ``dockctl.configs`` and read through
   ``importlib.resources`` (so an installed wheel works from any directory).

A relative name given on the command line that is not a file as given is looked up by the same
relative name (a leading ``configs/`` dropped) in steps 2 and 3: ``--scenario
configs/scenarios/demo.yaml`` works in the checkout and anywhere else. A file found nowhere is an
``InputError`` (exit 2) that names every place searched.

Every file found is remembered for the process (``resolved_configs()``): the CLI prints them in
one line and the recording stores them in its ``configs`` metadata record.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import enum
import threading
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from dockctl.host.errors import ConfigError, InputError

CONFIG_PACKAGE = "dockctl.configs"
WORKING_DIRECTORY_FOLDER = "configs"
_SUFFIXES = (".yaml", ".yml", ".csv")  # .csv: point lists beside a measurement file


class ConfigSource(enum.Enum):
    """Where a configuration file was found."""

    GIVEN = "given"  # named on the command line or by another config file
    WORKING_DIRECTORY = "working directory"  # ./configs/ of the working directory
    PACKAGED = "packaged default"  # package data of dockctl.configs


@dataclasses.dataclass(frozen=True)
class ConfigFile:
    """A resolved configuration file.

    Attributes:
        name: its role, the default file name relative to the configs folder
            (``mechanism.yaml``, ``scenarios/demo.yaml``).
        path: the file that is read (absolute).
        source: where it was found.
    """

    name: str
    path: Path
    source: ConfigSource

    def describe(self) -> str:
        """``name path (source)``, as printed by the CLI."""
        return f"{self.name} {self.path} ({self.source.value})"


_lock = threading.Lock()
_resolved: dict[str, ConfigFile] = {}
_extracted = contextlib.ExitStack()
atexit.register(_extracted.close)


def _packaged_root() -> Traversable:
    return resources.files(CONFIG_PACKAGE)


def _packaged(relative: Path) -> tuple[Traversable, str]:
    node = _packaged_root().joinpath(*relative.parts)
    return node, f"packaged {CONFIG_PACKAGE}/{relative.as_posix()}"


def _as_path(node: Traversable) -> Path:
    if isinstance(node, Path):
        return node.resolve()
    return _extracted.enter_context(resources.as_file(node))  # a zipped install: extracted


def _relative_name(given: Path) -> Path | None:
    """The name under the configs folder for a relative path given on the command line."""
    if given.is_absolute() or ".." in given.parts:
        return None
    parts = given.parts
    if parts and parts[0] == WORKING_DIRECTORY_FOLDER:
        parts = parts[1:]
    return Path(*parts) if parts else None


def _remember(found: ConfigFile) -> ConfigFile:
    with _lock:
        _resolved[found.name] = found
    return found


def find_config(
    name: str,
    given: str | Path | None = None,
    *,
    option: str | None = None,
    cwd: str | Path | None = None,
) -> ConfigFile:
    """Find one configuration file (command line, then ``./configs/``, then packaged).

    Args:
        name: the default file name relative to the configs folder (``machine.yaml``); also
            the role it is remembered under.
        given: the path named on the command line or by another config file, or None.
        option: the option that named it (``--machine``), for the error message.
        cwd: the working directory (default: the process's).

    Returns:
        The resolved ``ConfigFile`` (also remembered for ``resolved_configs()``).

    Raises:
        ConfigError: the file is found nowhere (exit 2); the message lists every place searched.
    """
    base = Path.cwd() if cwd is None else Path(cwd)
    searched: list[str] = []
    relative: Path | None = Path(name)
    if given is not None:
        path = Path(given).expanduser()
        full = path if path.is_absolute() else base / path
        if full.exists():  # the loader reports a directory or a device file itself
            return _remember(ConfigFile(name, full.resolve(), ConfigSource.GIVEN))
        searched.append(str(path))
        relative = _relative_name(path)
    if relative is not None:
        local = base / WORKING_DIRECTORY_FOLDER / relative
        if str(local) not in searched and local.is_file():
            return _remember(ConfigFile(name, local.resolve(), ConfigSource.WORKING_DIRECTORY))
        searched.append(f"{local}")
        node, label = _packaged(relative)
        if node.is_file():
            return _remember(ConfigFile(name, _as_path(node), ConfigSource.PACKAGED))
        searched.append(label)
    what = f"{option} {given}" if option and given is not None else f"config {name}"
    unique = list(dict.fromkeys(searched))
    raise ConfigError(f"{what}: no such file; searched {', '.join(unique)}")


def resolved_configs() -> tuple[ConfigFile, ...]:
    """Every configuration file found by ``find_config`` in this process, in order."""
    with _lock:
        return tuple(_resolved.values())


def resolved_configs_line() -> str:
    """One line naming every configuration file used (empty if none)."""
    used = resolved_configs()
    if not used:
        return ""
    return "configs: " + "; ".join(c.describe() for c in used)


def forget_resolved_configs() -> None:
    """Clear the record of resolved files (a new run in the same process, e.g. in tests)."""
    with _lock:
        _resolved.clear()


def _walk(node: Traversable, prefix: Path) -> list[tuple[Path, Traversable]]:
    out: list[tuple[Path, Traversable]] = []
    for child in sorted(node.iterdir(), key=lambda c: c.name):
        if child.is_dir() and not child.name.startswith(("_", ".")):
            out += _walk(child, prefix / child.name)
        elif child.is_file() and child.name.endswith(_SUFFIXES):
            out.append((prefix / child.name, child))
    return out


def packaged_config_names() -> tuple[str, ...]:
    """The relative names of every packaged default (``machine.yaml``, ``scenarios/demo.yaml``)."""
    return tuple(rel.as_posix() for rel, _ in _walk(_packaged_root(), Path()))


def init_configs(directory: str | Path = WORKING_DIRECTORY_FOLDER) -> tuple[Path, ...]:
    """Write editable copies of every packaged default into ``directory``.

    Nothing is overwritten: if any target exists, nothing is written at all.

    Args:
        directory: where to write (default ``./configs``), created when missing.

    Returns:
        The files written.

    Raises:
        InputError: a target file exists, or the directory cannot be written (exit 2).
    """
    root = Path(directory)
    files = _walk(_packaged_root(), Path())
    existing = [str(root / rel) for rel, _ in files if (root / rel).exists()]
    if existing:
        raise InputError(
            f"config init: {len(existing)} file(s) exist, nothing written (refusing to "
            f"overwrite): {', '.join(existing)}"
        )
    written: list[Path] = []
    try:
        for rel, node in files:
            target = root / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            with open(target, "xb") as out:
                out.write(node.read_bytes())
            written.append(target)
    except OSError as err:
        for path in written:  # never leave half a set of configs behind
            path.unlink(missing_ok=True)
        raise InputError(f"config init: cannot write {directory}: {err.strerror or err}") from err
    return tuple(written)
