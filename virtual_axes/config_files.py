"""Strict reading of the drives' and the virtual tracker's YAML files.

The same guarantees as the host's loader (``host/configuration/yaml_files.py``), which this
package may not import: only a regular file (a FIFO, a device or a directory is refused at
once, never waited on), at most :data:`MAX_FILE_BYTES`, UTF-8, no duplicate key, at most
:data:`MAX_ALIASES` aliases and :data:`MAX_EXPANDED_NODES` values after alias expansion
(counted on the composed graph, never expanded), no number that is not finite or beyond
2^63. Every refusal is one ``ConfigError`` line naming the file, the line and the key.

Why here and not a module shared through ``protocol/``: the loader needs PyYAML, which
``protocol/`` (the wire spec; standard library only) does not use, and a configuration
file's syntax is no part of the wire spec. So virtual_axes keeps this thin copy of the
host's rules, and ``tests/configuration`` runs the same hostile files against both loaders.
"""

from __future__ import annotations

import math
import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

from dockctl.virtual_axes.errors import ConfigError

MAX_FILE_BYTES = 4_000_000
MAX_ALIASES = 100
MAX_EXPANDED_NODES = 200_000
MAX_INT = 2**63
MAX_FLOW_DEPTH = 32  # PyYAML's scanner costs O(depth^2) on nested flow collections
MAX_INDENT = 200
_FLOAT_12 = re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")


_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "a special file")


def _check_depth(text: str, path: Path) -> None:
    depth = 0
    for line_no, line in enumerate(text.splitlines(), start=1):
        if len(line) - len(line.lstrip(" ")) > MAX_INDENT:
            raise ConfigError(f"{path}:{line_no}: indented more than {MAX_INDENT} columns")
        for ch in line:
            depth = depth + 1 if ch in "[{" else max(depth - 1, 0) if ch in "]}" else depth
            if depth > MAX_FLOW_DEPTH:
                raise ConfigError(f"{path}:{line_no}: nested more than {MAX_FLOW_DEPTH} deep")


def _read_text(path: Path) -> str:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except OSError as err:
        raise ConfigError(f"{path}: cannot read: {err.strerror}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(f"{path}: is {_kind(info.st_mode)}, not a regular file")
        if info.st_size > MAX_FILE_BYTES:
            raise ConfigError(f"{path}: {info.st_size} bytes, more than {MAX_FILE_BYTES}")
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(MAX_FILE_BYTES + 1)
    finally:
        os.close(fd)
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f"{path}: more than {MAX_FILE_BYTES} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise ConfigError(f"{path}:{line}: not a UTF-8 text file (byte {err.start})") from None


class _Loader(yaml.SafeLoader):
    def __init__(self, text: str, name: str) -> None:
        super().__init__(text)
        self.name, self.aliases, self.keys = name, 0, []

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_ALIASES:
                raise self.refuse(self.peek_event(), f"more than {MAX_ALIASES} aliases")
        return super().compose_node(parent, index)

    def refuse(self, node: Any, message: str) -> ConfigError:
        key = f" {'.'.join(map(str, self.keys))}:" if self.keys else ""
        text = f"{self.name}:{node.start_mark.line + 1}:{key} {message}"
        return ConfigError(text.replace("\n", "\\n").replace("\r", "\\r"))


def _mapping(loader: _Loader, node: yaml.MappingNode) -> dict:
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, (str, int, float, bool)) and key is not None:
            raise loader.refuse(key_node, "a key must be a plain name")
        if key in out:
            raise loader.refuse(key_node, f"duplicate key {key!r}")
        loader.keys.append(key)
        out[key] = loader.construct_object(value_node, deep=True)
        loader.keys.pop()
    return out


def _cut(text: str) -> str:
    return text if len(text) <= 40 else f"{text[:20]}...({len(text)} characters)"


def _int(loader: _Loader, node: yaml.ScalarNode) -> int:
    try:
        value = loader.construct_yaml_int(node)
    except ValueError:
        raise loader.refuse(node, f"{_cut(node.value)} has too many digits") from None
    if abs(value) > MAX_INT:
        raise loader.refuse(node, f"{_cut(node.value)} is out of range")
    return value


def _float(loader: _Loader, node: yaml.ScalarNode) -> float:
    value = loader.construct_yaml_float(node)
    if not math.isfinite(value):
        raise loader.refuse(node, f"{_cut(node.value)} is not a finite number")
    return value


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)
_Loader.add_constructor("tag:yaml.org,2002:int", _int)
_Loader.add_constructor("tag:yaml.org,2002:float", _float)
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789"))


def _expanded_size(root: yaml.Node, loader: _Loader) -> None:
    sizes: dict[int, int] = {}

    def size(node: yaml.Node) -> int:
        if sizes.get(id(node), 0) < 0:
            raise loader.refuse(node, "a recursive alias")
        if id(node) in sizes:
            return sizes[id(node)]
        sizes[id(node)] = -1
        kids = (node.value if isinstance(node, yaml.SequenceNode) else
                [n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode)
                else [])
        total = 1
        for kid in kids:
            total += size(kid)
            if total > MAX_EXPANDED_NODES:
                raise loader.refuse(node, f"aliases expand to more than {MAX_EXPANDED_NODES} "
                                    "values")
        sizes[id(node)] = total
        return total

    size(root)


def load_yaml_file(path: str | Path) -> dict[str, Any] | None:
    """The top-level mapping of a YAML file (None if the file is empty).

    Raises:
        ConfigError: any refusal above, malformed YAML, or a top level that is not a mapping.
    """
    path = Path(path)
    text = _read_text(path)
    _check_depth(text, path)
    loader = None
    try:
        loader = _Loader(text, str(path))  # its reader checks the characters
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, loader)
        data = loader.construct_document(node)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err).strip().splitlines()[0]
        raise ConfigError(f"{path}{where}: malformed YAML: {problem}") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply") from None
    finally:
        if loader is not None:
            loader.dispose()
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping")
    return data
