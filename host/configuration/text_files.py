"""Reading a text file a user names: only a regular file, bounded, UTF-8, checked before a parser.

Every configuration and data file the host reads (the YAML kinds through
``yaml_files.load_yaml_mapping``, the point lists of a measurement file) comes through
:func:`read_text_file`, so that a FIFO, a device or a directory given as the file is refused
at once (``open()`` on a FIFO waits for a writer forever, ``/dev/zero`` never ends), a file
over the size cap is read no further, and bytes that are not UTF-8 are one line naming the
byte, never a traceback.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from dockctl.host.errors import ConfigError

#: No configuration or point list comes near this: a larger file is refused unread.
MAX_FILE_BYTES = 4_000_000
#: Bounds no configuration needs to come near: a hostile file is refused before PyYAML, whose
#: scanner costs O(depth^2) on nested flow collections and recurses once per level.
MAX_FLOW_DEPTH = 32
MAX_INDENT = 200

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def read_bytes(path: Path, what: str = "configuration file",
               max_bytes: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``.

    The file is opened non-blocking and checked with ``fstat`` on the open descriptor, so
    a FIFO swapped in after a first look is refused too, never waited on.

    Raises:
        ConfigError: missing, unreadable, not a regular file (naming what it is), or larger
            than ``max_bytes``.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: no such file") from err
    except IsADirectoryError as err:
        raise ConfigError(f"{path}: is a directory, not a {what}") from err
    except OSError as err:
        raise ConfigError(f"{path}: cannot read: {err.strerror}") from err
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(f"{path}: is {_kind(info.st_mode)}, not a {what} (a regular file)")
        if info.st_size > max_bytes:
            raise ConfigError(f"{path}: {info.st_size} bytes, more than {max_bytes}: a {what} "
                              "is far smaller")
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(max_bytes + 1)  # a file growing while read is cut here too
    except OSError as err:
        raise ConfigError(f"{path}: cannot read: {err.strerror}") from err
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise ConfigError(f"{path}: more than {max_bytes} bytes, a {what} is far smaller")
    return data


def read_text_file(path: str | Path, what: str = "configuration file",
                   max_bytes: int = MAX_FILE_BYTES) -> str:
    """The text of a regular UTF-8 file of at most ``max_bytes`` (see :func:`read_bytes`).

    Raises:
        ConfigError: as :func:`read_bytes`, or bytes that are not UTF-8 (naming the line).
    """
    path = Path(path)
    data = read_bytes(path, what, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise ConfigError(f"{path}:{line}: not a UTF-8 text file (invalid byte at offset "
                          f"{err.start})") from err


def precheck_yaml(path: Path, what: str = "configuration file") -> str:
    """The file's text (:func:`read_text_file`), refusing what would make the YAML parser slow
    or crash first: indentation or flow nesting deeper than any configuration needs.

    Raises:
        ConfigError: as :func:`read_text_file`, or too deep (file:line named).
    """
    text = read_text_file(path, what)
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
