"""Position scaling: drive counts <-> mm or degrees, one :class:`AxisScaling` per axis.

The drive speaks counts everywhere (0x6064, 0x607A, 0x60C1, ...). The count unit follows from
three CiA 402 objects, the same ones the drive holds:

* 0x608F position encoder resolution: ``increments`` per ``motor_revolutions``;
* 0x6091 gear ratio: ``motor_revolutions`` per ``shaft_revolutions``;
* 0x6092 feed constant: ``feed`` per ``shaft_revolutions``, in feed units of 0.001 mm (linear)
  or 0.001 degree (rotary).

``counts per feed unit = (608F.1/608F.2) * (6091.1/6091.2) / (6092.1/6092.2)``.

Defaults (documented in docs/protocol.md):

* Linear KYCT125 (ball screw, lead 5 mm): 1 count = 1 µm. The linear grating scale resolves
  10 µm, so the position actual value moves in steps of 10 counts (the drive's business).
* Rotary KYCT140 (worm gear 1:90, 2500-line encoder on the motor, x4 quadrature = 10000
  increments/rev): 1 count = 360 / 900000 deg = 0.0004 deg.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from dockctl.protocol.errors import EncodeError, ScalingError

INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1
FEED_UNITS_PER_UNIT = 1000  # feed constant unit: 0.001 mm or 0.001 deg


class AxisKind(enum.Enum):
    """Linear (mm) or rotary (degrees); value = 0x2030:08."""

    LINEAR = 0
    ROTARY = 1


@dataclass(frozen=True)
class AxisScaling:
    """The count unit of one axis, from 0x608F, 0x6091 and 0x6092.

    Attributes:
        kind: linear (positions in mm) or rotary (degrees).
        encoder_increments: 0x608F:01.
        encoder_motor_revolutions: 0x608F:02.
        gear_motor_revolutions: 0x6091:01.
        gear_shaft_revolutions: 0x6091:02.
        feed: 0x6092:01, in 0.001 mm (linear) or 0.001 deg (rotary).
        feed_shaft_revolutions: 0x6092:02.
    """

    kind: AxisKind
    encoder_increments: int
    encoder_motor_revolutions: int
    gear_motor_revolutions: int
    gear_shaft_revolutions: int
    feed: int
    feed_shaft_revolutions: int

    def __post_init__(self) -> None:
        for name in (
            "encoder_increments",
            "encoder_motor_revolutions",
            "gear_motor_revolutions",
            "gear_shaft_revolutions",
            "feed",
            "feed_shaft_revolutions",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ScalingError(f"{name} must be an int, got {value!r}")
            if not 1 <= value <= 0xFFFF_FFFF:
                raise ScalingError(f"{name}={value} outside 1..2^32-1 (UNSIGNED32, non-zero)")

    @property
    def counts_per_unit(self) -> float:
        """Counts per mm (linear) or per degree (rotary)."""
        per_motor_rev = self.encoder_increments / self.encoder_motor_revolutions
        motor_per_shaft = self.gear_motor_revolutions / self.gear_shaft_revolutions
        feed_per_shaft = self.feed / self.feed_shaft_revolutions
        return per_motor_rev * motor_per_shaft / feed_per_shaft * FEED_UNITS_PER_UNIT

    @property
    def unit(self) -> str:
        """'mm' or 'deg'."""
        return "mm" if self.kind is AxisKind.LINEAR else "deg"

    def to_counts(self, position: float) -> int:
        """Position in mm/deg -> counts (nearest, ties to even).

        Raises:
            EncodeError: NaN/inf or outside INTEGER32.
        """
        if not math.isfinite(position):
            raise EncodeError(f"position {position!r} {self.unit} is not finite")
        counts = round(position * self.counts_per_unit)
        if not INT32_MIN <= counts <= INT32_MAX:
            raise EncodeError(f"position {position} {self.unit} = {counts} counts outside int32")
        return counts

    def from_counts(self, counts: int) -> float:
        """Counts -> mm (linear) or degrees (rotary)."""
        return counts / self.counts_per_unit

    def velocity_to_counts(self, velocity: float) -> int:
        """mm/s or deg/s -> counts/s (for 0x6081, 0x6099, ...); magnitude, rounded.

        Raises:
            EncodeError: NaN/inf or outside UNSIGNED32.
        """
        if not math.isfinite(velocity):
            raise EncodeError(f"velocity {velocity!r} {self.unit}/s is not finite")
        counts = round(abs(velocity) * self.counts_per_unit)
        if counts > 0xFFFF_FFFF:
            raise EncodeError(f"velocity {velocity} {self.unit}/s outside UNSIGNED32 counts/s")
        return counts

    def objects(self) -> dict[tuple[int, int], int]:
        """The (index, subindex) -> value SDO writes that give a drive this scaling."""
        return {
            (0x608F, 1): self.encoder_increments,
            (0x608F, 2): self.encoder_motor_revolutions,
            (0x6091, 1): self.gear_motor_revolutions,
            (0x6091, 2): self.gear_shaft_revolutions,
            (0x6092, 1): self.feed,
            (0x6092, 2): self.feed_shaft_revolutions,
        }


def linear_scaling(lead_mm: float = 5.0, encoder_increments: int = 5000) -> AxisScaling:
    """Scaling of a ball-screw stage: ``encoder_increments`` per motor rev, ``lead_mm`` per rev.

    The default gives 1 count = 1 µm (KYCT125, lead 5 mm).
    """
    feed = round(lead_mm * FEED_UNITS_PER_UNIT)
    return AxisScaling(AxisKind.LINEAR, encoder_increments, 1, 1, 1, feed, 1)


def rotary_scaling(gear_ratio: int = 90, encoder_lines: int = 2500) -> AxisScaling:
    """Scaling of a worm-gear table: encoder (x4 quadrature) on the motor, ``gear_ratio``:1.

    The default gives 900000 counts per table revolution (KYCT140, 1:90, 2500 lines).
    """
    return AxisScaling(
        AxisKind.ROTARY, 4 * encoder_lines, 1, gear_ratio, 1, 360 * FEED_UNITS_PER_UNIT, 1
    )


#: Default scaling of the linear KYCT125 stages (J1-J3, J5-J7): 1 count = 1 µm.
KYCT125_SCALING = linear_scaling()
#: Default scaling of the rotary KYCT140 tables (J4, J8): 1 count = 0.0004 deg.
KYCT140_SCALING = rotary_scaling()
#: Feedback quantum of the linear grating scale (10 µm) in counts of KYCT125_SCALING.
LINEAR_GRATING_QUANTUM_COUNTS = 10
