"""Errors of position fitting, placed in the host's error tree (host/errors.py).

A refused fit is bad input (exit 2); a fine alignment that meets an oversized correction, or a
measurement command that fails while aligning, aborts the operation (exit 3).
"""

from __future__ import annotations

from dockctl.host.errors import InputError, MotionAborted


class FitError(InputError):
    """The measurement cannot give a trustworthy pose: too few or collinear points, a residual
    above tolerance (a bumped target), or a pose that disagrees with the encoders."""


class AlignmentFault(MotionAborted):
    """The fine alignment was stopped: a correction above the bound, or a failed measurement.

    Attributes:
        iterations: the alignment records made before the fault (oldest first).
    """

    def __init__(self, message: str, iterations: tuple = ()) -> None:
        super().__init__(message)
        self.iterations = iterations
