"""Strict YAML reading for every config file: source lines kept, duplicate and unknown keys
refused.

Every mapping comes back as a :class:`LineDict`, a ``dict`` that remembers the source line of
each key, so that a typo can be reported as ``mechanism.yaml:12: unknown key 'max_jrek' in
joints[2]`` (the way Klipper reports unused options) instead of being swallowed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml
from dockctl.host.errors import ConfigError


def _one_line(message: str) -> str:
    """Escape line breaks so that an error is always one line on stderr."""
    return message.replace("\r", "\\r").replace("\n", "\\n")


class LineDict(dict):
    """A parsed YAML mapping that remembers the 1-based source line of every key."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.key_lines: dict[Any, int] = {}
        self.line: int = 0


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that builds LineDicts and refuses duplicate keys."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode) -> LineDict:
    loader.flatten_mapping(node)
    out = LineDict()
    out.line = node.start_mark.line + 1
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, (str, int, float, bool)) and key is not None:
            raise ConfigError(
                f"{loader.name}:{key_node.start_mark.line + 1}: a key must be a plain name, "
                f"got a {type(key).__name__}"
            )
        if key in out:
            raise ConfigError(
                _one_line(f"{loader.name}:{key_node.start_mark.line + 1}: duplicate key {key!r}")
            )
        out[key] = loader.construct_object(value_node, deep=True)
        out.key_lines[key] = key_node.start_mark.line + 1
    return out


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


#: Bounds no configuration needs to come near: a hostile file is refused before PyYAML, whose
#: scanner costs O(depth^2) on nested flow collections and recurses once per level.
MAX_FILE_BYTES = 4_000_000
MAX_FLOW_DEPTH = 32
MAX_INDENT = 200


#: No integer in a configuration is larger (seeds are u32, counts are far smaller).
MAX_CONFIG_INT = 2**63


def _short(value: Any) -> str:
    """A value for a message: long reprs (a 400-digit integer) are cut."""
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:20]}...({len(text)} characters)"


def precheck_yaml(path: Path, what: str = "configuration file") -> str:
    """The file's text, refusing what would make the YAML parser slow or crash first.

    Raises:
        ConfigError: missing, unreadable, larger than :data:`MAX_FILE_BYTES`, not UTF-8,
            indented or nested deeper than any configuration needs (file:line named).
    """
    try:
        with path.open("rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)  # /dev/zero must not fill the memory
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: no such file") from err
    except OSError as err:
        raise ConfigError(f"{path}: cannot read: {err.strerror}") from err
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f"{path}: more than {MAX_FILE_BYTES} bytes, a {what} is far smaller")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not a YAML text file (invalid UTF-8 at byte {err.start})") \
            from err
    depth = 0
    for line_no, line in enumerate(text.splitlines(), start=1):
        if len(line) - len(line.lstrip(" ")) > MAX_INDENT:
            raise ConfigError(f"{path}:{line_no}: indented more than {MAX_INDENT} columns")
        for ch in line:  # brackets inside quoted strings count too: harmless for our files
            depth = depth + 1 if ch in "[{" else max(depth - 1, 0) if ch in "]}" else depth
            if depth > MAX_FLOW_DEPTH:
                raise ConfigError(f"{path}:{line_no}: nested more than {MAX_FLOW_DEPTH} "
                                  "levels deep")
    return text


def load_yaml_mapping(path: str | Path) -> LineDict:
    """Read a YAML file whose top level is a mapping.

    Args:
        path: file to read.

    Returns:
        The top-level mapping (nested mappings are LineDicts too).

    Raises:
        ConfigError: missing or unreadable file, malformed YAML, duplicate key, or a top level
            that is not a mapping.
    """
    path = Path(path)
    text = precheck_yaml(path)
    loader = None
    try:
        loader = _StrictLoader(text)  # the reader already checks the characters
        loader.name = str(path)
        data = loader.get_single_data()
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
    if data is None:
        raise ConfigError(f"{path}: the file is empty")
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
