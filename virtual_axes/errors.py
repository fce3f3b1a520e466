"""The error tree of the virtual axes package."""

from __future__ import annotations


class VirtualAxesError(Exception):
    """Base of every expected error raised by ``virtual_axes``."""


class ConfigError(VirtualAxesError):
    """A drive configuration is malformed, has unknown keys or out-of-range values.

    ``exit_code`` 2 (bad input) is the plugin contract with dockctl's CLI, which cannot import
    this package: an error raised by a backend that carries an ``exit_code`` is printed as one
    line and exits with it (embedded drives started by ``dockctl home --drive-config FILE``).
    """

    exit_code = 2


class NotRunningError(VirtualAxesError):
    """An operation needs the drives running (``DriveSet.start`` not called or already stopped)."""


class DriveLoopCrashed(VirtualAxesError):
    """The drive loop thread died: the drives are silent; the hosting process must end."""
