"""Parsing of command-line values: one line naming the option, the value and the bound.

Every check here runs before a command touches the bus or the disk.
"""

from __future__ import annotations

import math

from dockctl.host.errors import InputError
from dockctl.host.planning import Pose


def parse_int(text: str, option: str, minimum: int, maximum: int | None = None) -> int:
    """An integer within [minimum, maximum].

    Raises:
        InputError: not an integer, or out of bounds.
    """
    try:
        value = int(str(text).strip())
    except ValueError:
        raise InputError(f"--{option}: expected an integer, got {text!r}") from None
    if value < minimum or (maximum is not None and value > maximum):
        bound = f">= {minimum}" if maximum is None else f"within {minimum}..{maximum}"
        raise InputError(f"--{option}: must be {bound}, got {value}")
    return value


def parse_float(text: str, option: str, above: float, maximum: float | None = None,
                minimum: float | None = None) -> float:
    """A finite number in (above, maximum], and at least ``minimum`` where given.

    Raises:
        InputError: not a number, not finite, or out of bounds.
    """
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--{option}: expected a number, got {text!r}") from None
    if not math.isfinite(value) or value <= above:
        raise InputError(f"--{option}: must be a finite number > {above:g}, got {text!r}")
    if minimum is not None and value < minimum:
        raise InputError(f"--{option}: must be >= {minimum:g}, got {value:g}")
    if maximum is not None and value > maximum:
        raise InputError(f"--{option}: must be <= {maximum:g}, got {value:g}")
    return value


def parse_choice(text: str, option: str, choices: tuple[str, ...]) -> str:
    """One of ``choices`` (case-insensitive).

    Raises:
        InputError: naming the choices.
    """
    value = str(text).strip().lower()
    if value not in choices:
        raise InputError(f"--{option}: {text!r} is not one of {', '.join(choices)}")
    return value


def parse_pose(text: str, what: str) -> Pose:
    """``X,Y,Z,YAW,PITCH,ROLL`` (mm, deg) -> Pose; InputError naming ``what`` on bad input."""
    parts = [s.strip() for s in str(text).split(",")]
    if len(parts) != 6:
        raise InputError(f"--{what}: expected 6 comma-separated numbers X,Y,Z,YAW,PITCH,ROLL, "
                         f"got {len(parts)} in {text!r}")
    values = []
    for name, s in zip(("X", "Y", "Z", "A", "B", "G"), parts):
        try:
            v = float(s)
        except ValueError:
            raise InputError(f"--{what}: {name} is not a number: {s!r}") from None
        if not math.isfinite(v):
            raise InputError(f"--{what}: {name} must be finite, got {s!r}")
        values.append(v)
    return Pose.from_sequence(values)
