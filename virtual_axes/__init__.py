"""Simulated firmware of the eight KYCT axis drives (CANopen CiA 301 + CiA 402 on python-can).

Layout (a reader should guess a file's job from its path):

- ``drive_config``: per-axis mechanics from YAML (paper section 3.3, Table 4 defaults);
- ``physics``: stepper, ball screw / worm gear, grating scale / encoder, switches — ground truth;
- ``ramp``: discrete trapezoidal ramps; ``homing``: CiA 402 homing methods 17–22, 35, 37;
- ``interpolation``: the mode-7 setpoint buffer and stream clock;
- ``cia402``: the power state machine; ``nmt``: NMT slave, heartbeat producer/consumer;
- ``objects``: object values and PDOs compiled from the mapping objects;
- ``drive``: one drive (resets, NMT, the tick) with its mixins ``object_writes`` (SDO hooks,
  object writes), ``process_data`` (PDO, SYNC, EMCY), ``application`` (CiA 402 reactions),
  ``fault_reactions`` (faults, stop ramps, monitors) and ``modes`` (pp, hm, ip);
- ``runtime``: the one-thread loop; ``drive_set``: eight drives, faults, ground truth;
- ``embedded``: the in-process backend; ``cli``: ``dockctl virtual-axes`` / ``python -m``.

Imports ``protocol`` and never ``host``. See docs/virtual_axes.md.
"""

from dockctl.virtual_axes.drive_set import LOCAL_UDP_GROUP, DriveSet, Faults
from dockctl.virtual_axes.embedded import EmbeddedBackend
from dockctl.virtual_axes.errors import (
    ConfigError,
    DriveLoopCrashed,
    NotRunningError,
    VirtualAxesError,
)

__all__ = [
    "LOCAL_UDP_GROUP",
    "ConfigError",
    "DriveLoopCrashed",
    "DriveSet",
    "EmbeddedBackend",
    "Faults",
    "NotRunningError",
    "VirtualAxesError",
]
