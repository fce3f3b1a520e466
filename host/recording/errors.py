"""Errors of the recording package."""

from __future__ import annotations

from dockctl.host.errors import InputError


class RecordingError(InputError):
    """A recording cannot be created, written, finalised or read (exit code 2).

    Raised by ``open_recording`` before any motion starts, so that a run that could not be
    recorded never moves the machine.
    """
