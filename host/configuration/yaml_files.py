"""Strict YAML reading for every config file: source lines kept, duplicate and unknown keys
refused.

Every mapping comes back as a :class:`LineDict`, a ``dict`` that remembers the source line of
each key, so that a typo can be reported as ``mechanism.yaml:12: unknown key 'max_jrek' in
joints[2]`` (the way Klipper reports unused options) instead of being swallowed.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml
from dockctl.host.configuration.text_files import (
    MAX_FILE_BYTES,
    MAX_FLOW_DEPTH,
    MAX_INDENT,
    precheck_yaml,
    read_text_file,
)
from dockctl.host.errors import ConfigError

__all__ = ["MAX_FILE_BYTES", "MAX_FLOW_DEPTH", "MAX_INDENT", "LineDict", "Section",
           "load_yaml_mapping", "precheck_yaml", "read_text_file"]


def _one_line(message: str) -> str:
    """Escape line breaks so that an error is always one line on stderr."""
    return message.replace("\r", "\\r").replace("\n", "\\n")


class LineDict(dict):
    """A parsed YAML mapping that remembers the 1-based source line of every key."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.key_lines: dict[Any, int] = {}
        self.line: int = 0




#: No integer in a configuration is larger (seeds are u32, counts are far smaller).
MAX_CONFIG_INT = 2**63
#: A configuration uses few anchors, if any: more aliases than this, or a document whose
#: aliases would expand it to more nodes than this, is refused on the composed node graph,
#: before anything is built from it (a "billion laughs" file is never expanded).
MAX_ALIASES = 100
MAX_EXPANDED_NODES = 200_000


def _cut(text: str) -> str:
    """A scalar's source text for a message, a long one (a 400-digit integer) cut."""
    return text if len(text) <= 40 else f"{text[:20]}...({len(text)} characters)"


def _short(value: Any) -> str:
    """A value for a message: long reprs (a 400-digit integer) are cut."""
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:20]}...({len(text)} characters)"


#: YAML 1.2's float form (``1e-3``, ``1e999``): PyYAML's 1.1 resolver needs a dot and a signed
#: exponent and would read these as strings, which no number check would then see.
_FLOAT_12 = re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that counts aliases while composing, builds LineDicts, refuses duplicate
    keys and numbers that are not finite or out of range (naming file, line and key)."""

    def __init__(self, text: str, name: str) -> None:
        super().__init__(text)
        self.name = name
        self.aliases = 0
        self.keys: list[Any] = []  # the mapping keys being built, innermost last

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_ALIASES:
                line = self.peek_event().start_mark.line + 1
                raise ConfigError(f"{self.name}:{line}: more than {MAX_ALIASES} aliases (*name); "
                                  "refused unexpanded")
        return super().compose_node(parent, index)

    def refuse(self, node: yaml.Node, message: str) -> ConfigError:
        """A ConfigError at the node's line, naming the key being read (``docking.standoff_mm``)."""
        key = f" {'.'.join(map(str, self.keys))}:" if self.keys else ""
        return ConfigError(_one_line(f"{self.name}:{node.start_mark.line + 1}:{key} {message}"))


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode) -> LineDict:
    loader.flatten_mapping(node)
    out = LineDict()
    out.line = node.start_mark.line + 1
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, (str, int, float, bool)) and key is not None:
            raise loader.refuse(key_node, f"a key must be a plain name, got a "
                                f"{type(key).__name__}")
        if key in out:
            raise loader.refuse(key_node, f"duplicate key {key!r}")
        loader.keys.append(key)
        out[key] = loader.construct_object(value_node, deep=True)
        loader.keys.pop()
        out.key_lines[key] = key_node.start_mark.line + 1
    return out


def _construct_int(loader: _StrictLoader, node: yaml.ScalarNode) -> int:
    try:
        value = loader.construct_yaml_int(node)
    except ValueError:  # more digits than Python converts
        raise loader.refuse(node, f"{_cut(node.value)} has more digits than can be read") \
            from None
    if abs(value) > MAX_CONFIG_INT:
        raise loader.refuse(node, f"{_cut(node.value)} is out of range (an integer of at "
                            "most 2^63)")
    return value


def _construct_float(loader: _StrictLoader, node: yaml.ScalarNode) -> float:
    value = loader.construct_yaml_float(node)
    if not math.isfinite(value):
        raise loader.refuse(node, f"{_cut(node.value)} is not a finite number")
    return value


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_StrictLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)
_StrictLoader.add_constructor("tag:yaml.org,2002:float", _construct_float)
_StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12,
                                    list("-+0123456789"))


def _check_expansion(root: yaml.Node, name: str) -> None:
    """Refuse a node graph whose aliases would expand it past MAX_EXPANDED_NODES (or that
    contains itself), counted with each shared node's size remembered: never expanded."""
    sizes: dict[int, int] = {}

    def size(node: yaml.Node) -> int:
        if id(node) in sizes:
            if sizes[id(node)] < 0:
                raise ConfigError(f"{name}:{node.start_mark.line + 1}: a recursive alias")
            return sizes[id(node)]
        sizes[id(node)] = -1
        total = 1
        if isinstance(node, yaml.SequenceNode):
            children = node.value
        elif isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        else:
            children = []
        for child in children:
            total += size(child)
            if total > MAX_EXPANDED_NODES:
                raise ConfigError(f"{name}:{node.start_mark.line + 1}: its aliases expand to "
                                  f"more than {MAX_EXPANDED_NODES} values; refused unexpanded")
        sizes[id(node)] = total
        return total

    size(root)


def load_yaml_mapping(path: str | Path, what: str = "configuration file") -> LineDict:
    """Read a YAML file whose top level is a mapping: the one loader of every YAML kind.

    The file is read by :func:`precheck_yaml` (a regular UTF-8 file under the size cap, not
    nested too deep), composed with aliases counted, checked for alias expansion, then built.

    Args:
        path: file to read.
        what: what the file is, for messages ("scenario", "measurement file").

    Returns:
        The top-level mapping (nested mappings are LineDicts too).

    Raises:
        ConfigError: missing, unreadable or non-regular file, malformed YAML, too many
            aliases or an alias bomb, a duplicate key, a number that is not finite or out of
            range, or a top level that is not a mapping (one line, file:line: key).
    """
    path = Path(path)
    text = precheck_yaml(path, what)
    loader = None
    try:
        loader = _StrictLoader(text, str(path))  # its reader checks the characters
        node = loader.get_single_node()
        if node is None:
            raise ConfigError(f"{path}: the file is empty")
        _check_expansion(node, str(path))
        data = loader.construct_document(node)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = f":{mark.line + 1}" if mark is not None else ""
        problem = (err.problem or err.context or "syntax error").strip()
        raise ConfigError(_one_line(f"{path}{where}: malformed YAML: {problem}")) from err
    except yaml.YAMLError as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ConfigError(f"{path}: malformed YAML: {first}") from err
    except RecursionError as err:  # nested block mappings past the precheck's reach
        raise ConfigError(f"{path}: nested too deeply") from err
    finally:
        if loader is not None:
            loader.dispose()
    if not isinstance(data, LineDict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


class Section:
    """One mapping being read: typed getters that name the file, line and key on error."""

    def __init__(self, data: Any, path: str | Path, where: str) -> None:
        self.path = str(path)
        self.where = where
        if not isinstance(data, dict):
            raise ConfigError(f"{self.path}: {where or 'top level'}: expected a mapping")
        self.data = data
        self._used: set[Any] = set()

    def _loc(self, key: Any | None = None) -> str:
        lines = getattr(self.data, "key_lines", {})
        line = lines.get(key) if key is not None else getattr(self.data, "line", 0)
        prefix = f"{self.path}:{line}" if line else self.path
        return f"{prefix}: {self.where + '.' if self.where else ''}{key if key is not None else ''}"

    def error(self, key: Any, message: str) -> ConfigError:
        """A ConfigError naming this key's file and line (always one line)."""
        return ConfigError(_one_line(f"{self._loc(key)}: {message}"))

    def has(self, key: str) -> bool:
        """Whether the key is present."""
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        """The value as parsed, marking the key as used."""
        self._used.add(key)
        if key not in self.data:
            if default is ...:
                line = getattr(self.data, "line", 0)
                prefix = f"{self.path}:{line}" if line else self.path
                raise ConfigError(
                    _one_line(f"{prefix}: {self.where or 'top level'}: missing key {key!r}")
                )
            return default
        return self.data[key]

    def float(
        self,
        key: str,
        default: Any = ...,
        *,
        minval: float | None = None,
        maxval: float | None = None,
        above: float | None = None,
        below: float | None = None,
    ) -> float:
        """A finite float within the given bounds."""
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"expected a number, got {_short(value)}")
        try:
            value = float(value)
        except OverflowError:  # a 400-digit integer
            raise self.error(key, f"{_short(value)} is out of range") from None
        if not math.isfinite(value):
            raise self.error(key, f"must be finite, got {value}")
        if minval is not None and value < minval:
            raise self.error(key, f"{value} is below the minimum {minval}")
        if maxval is not None and value > maxval:
            raise self.error(key, f"{value} is above the maximum {maxval}")
        if above is not None and value <= above:
            raise self.error(key, f"{value} must be above {above}")
        if below is not None and value >= below:
            raise self.error(key, f"{value} must be below {below}")
        return value

    def str(self, key: str, default: Any = ..., choices: Iterable[str] | None = None) -> str:
        """A string, optionally one of ``choices``."""
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(key, f"{value!r} is not one of {', '.join(sorted(choices))}")
        return value

    def int(self, key: str, default: Any = ..., *, minval: int | None = None) -> int:
        """An integer, optionally at least ``minval``."""
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"expected an integer, got {_short(value)}")
        if abs(value) > MAX_CONFIG_INT:
            raise self.error(key, f"{_short(value)} is out of range")
        if minval is not None and value < minval:
            raise self.error(key, f"{value} is below the minimum {minval}")
        return value

    def list(self, key: str, default: Any = ...) -> list[Any]:
        """A YAML sequence."""
        value = self.raw(key, default)
        if not isinstance(value, list):
            raise self.error(key, f"expected a list, got {value!r}")
        return value

    def section(self, key: str) -> Section:
        """A nested mapping."""
        value = self.raw(key)
        if not isinstance(value, dict):
            raise self.error(key, f"expected a mapping, got {value!r}")
        return Section(value, self.path, f"{self.where + '.' if self.where else ''}{key}")

    def finish(self) -> None:
        """Refuse every key that no getter asked for (a typo or an unsupported option)."""
        for key in self.data:
            if key not in self._used:
                raise self.error(key, "unknown key")
