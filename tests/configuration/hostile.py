"""Hostile versions of a valid file, the same for every file kind the CLI reads.

Each case turns a valid file (its text, the line and the number to spoil) into a hostile one
at ``target`` and says what the refusal must name: the line (None: the file has no usable line,
e.g. a FIFO) and a fragment of the message.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

#: 12 levels of 10 aliases: 110 aliases, refused on the alias count.
ALIAS_COUNT_LEVELS = 12
#: 6 levels of 10 aliases: 50 aliases, but 10^6 values expanded, refused on the size.
ALIAS_SIZE_LEVELS = 6


def alias_bomb(levels: int, width: int = 10) -> str:
    """A one-line flow sequence whose anchors each repeat the previous one ``width`` times."""
    parts = ["&a0 [" + ", ".join(["lol"] * width) + "]"]
    for k in range(1, levels):
        parts.append(f"&a{k} [" + ", ".join([f"*a{k - 1}"] * width) + "]")
    return "[" + ", ".join(parts) + "]"


@dataclass(frozen=True)
class Valid:
    """A valid file and a number in it to spoil.

    Attributes:
        text: the file's text.
        anchor: text in it holding the number (its first occurrence is spoilt).
        key: the key that number belongs to, as the refusal names it.
        number: the number inside ``anchor`` (default: all of it).
    """

    text: str
    anchor: str
    key: str
    number: str = ""

    @property
    def number_line(self) -> int:
        return self.text[: self.text.index(self.anchor)].count("\n") + 1

    def with_number(self, new: str) -> str:
        spoilt = self.anchor.replace(self.number or self.anchor, new, 1)
        return self.text.replace(self.anchor, spoilt, 1)

    def first_key(self) -> str:
        for line in self.text.splitlines():
            if line and not line.startswith(("#", " ", "-")) and ":" in line:
                return line.split(":", 1)[0]
        raise ValueError("no top-level key")


def _text(valid: Valid, target: Path, text: str) -> None:
    target.write_text(text, encoding="utf-8")


def write_case(case: str, valid: Valid, target: Path) -> tuple[Path, int | None, str]:
    """Write the hostile file of ``case`` at ``target``: (the path to give, its line, a
    fragment the one-line refusal must contain)."""
    line = valid.number_line
    if case == "400-digit integer":
        _text(valid, target, valid.with_number("9" * 400))
        return target, line, f"{valid.key}: 99999"
    if case == "1e999":
        _text(valid, target, valid.with_number("1e999"))
        return target, line, "1e999 is not a finite number"
    if case == "NaN":
        _text(valid, target, valid.with_number(".nan"))
        return target, line, ".nan is not a finite number"
    if case == "inf":
        _text(valid, target, valid.with_number("-.inf"))
        return target, line, "-.inf is not a finite number"
    if case == "alias bomb as an extra key":
        bomb_line = valid.text.count("\n") + 1 + (0 if valid.text.endswith("\n") else 1)
        _text(valid, target, valid.text + ("" if valid.text.endswith("\n") else "\n")
              + "zz_extra: " + alias_bomb(ALIAS_COUNT_LEVELS) + "\n")
        return target, bomb_line, "aliases"
    if case == "alias bomb as a value":
        _text(valid, target, valid.with_number(alias_bomb(ALIAS_SIZE_LEVELS)))
        return target, line, "aliases"
    if case == "duplicate key":
        key = valid.first_key()
        dup_line = valid.text.count("\n") + 1 + (0 if valid.text.endswith("\n") else 1)
        _text(valid, target, valid.text + ("" if valid.text.endswith("\n") else "\n")
              + f"{key}: null\n")
        return target, dup_line, f"duplicate key '{key}'"
    if case == "non-UTF-8":
        _text(valid, target, "")
        target.write_bytes(valid.text.encode() + b"# \xff\xfe latin-1 \xe9\n")
        return target, valid.text.count("\n") + 1, "not a UTF-8 text file"
    if case == "over the size cap":
        _text(valid, target, valid.text + "\n# " + "x" * 4_000_001 + "\n")
        return target, None, "more than 4000000"
    if case == "FIFO":
        os.mkfifo(target)
        return target, None, "FIFO"
    if case == "device":
        return Path("/dev/zero"), None, "character device"
    if case == "directory":
        target.mkdir()
        return target, None, "directory"
    raise ValueError(case)


YAML_CASES = ("400-digit integer", "1e999", "NaN", "inf", "alias bomb as an extra key",
              "alias bomb as a value", "duplicate key", "non-UTF-8", "over the size cap",
              "FIFO", "device", "directory")
