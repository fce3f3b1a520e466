"""The error tree of the virtual axes package."""

from __future__ import annotations


class VirtualAxesError(Exception):
    """Base of every expected error raised by ``virtual_axes``."""


class ConfigError(VirtualAxesError):
    """A drive configuration is malformed, has unknown keys or out-of-range values."""


class NotRunningError(VirtualAxesError):
    """An operation needs the drives running (``DriveSet.start`` not called or already stopped)."""


class DriveLoopCrashed(VirtualAxesError):
    """The drive loop thread died: the drives are silent; the hosting process must end."""
