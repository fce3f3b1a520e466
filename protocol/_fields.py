"""Field checks shared by the codecs (private)."""

from __future__ import annotations

import enum
from typing import TypeVar

from dockctl.protocol.errors import DecodeError, EncodeError

E = TypeVar("E", bound=enum.Enum)

U8 = (0, 0xFF)
U16 = (0, 0xFFFF)
U32 = (0, 0xFFFF_FFFF)
I8 = (-0x80, 0x7F)
I16 = (-0x8000, 0x7FFF)
I32 = (-0x8000_0000, 0x7FFF_FFFF)


def check_int(name: str, value: object, bounds: tuple[int, int]) -> int:
    """``value`` if it is an int within ``bounds`` (inclusive), else EncodeError naming both."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise EncodeError(f"{name} must be an int, got {value!r}")
    low, high = bounds
    if not low <= value <= high:
        raise EncodeError(f"{name}={value} outside {low}..{high}")
    return value


def check_enum(name: str, value: object, kind: type[E]) -> E:
    """``value`` if it is a member of ``kind``, else EncodeError."""
    if not isinstance(value, kind):
        raise EncodeError(f"{name} must be a {kind.__name__}, got {value!r}")
    return value


def enum_from(name: str, value: int, kind: type[E]) -> E:
    """The member of ``kind`` with ``value``, else DecodeError (for decoders)."""
    try:
        return kind(value)
    except ValueError as err:
        raise DecodeError(f"{name}: {value!r} is not a valid {kind.__name__}") from err


def check_length(what: str, data: bytes, *lengths: int) -> None:
    """DecodeError unless ``len(data)`` is one of ``lengths``."""
    if len(data) not in lengths:
        allowed = " or ".join(str(n) for n in lengths)
        raise DecodeError(f"{what}: {len(data)} data bytes, expected {allowed}")
