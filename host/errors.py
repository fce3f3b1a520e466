"""The error tree of the host package, with the CLI exit code each kind maps to.

Exit codes (documented in README.md): 0 done, 2 bad input, 3 motion aborted (e-stop or fault),
4 bus or drive not reachable.
"""

from __future__ import annotations


class DockctlError(Exception):
    """Base of every expected host error; the CLI prints it as one line."""

    exit_code: int = 1


class InputError(DockctlError):
    """Bad input: malformed file, unparseable value, NaN, unknown option value."""

    exit_code = 2


class ConfigError(InputError):
    """A configuration file is missing, malformed or has unknown or out-of-range keys."""


class ReachError(InputError):
    """A pose or trajectory needs a joint beyond its stroke or limits."""


class PlanningError(DockctlError):
    """The planner found no feasible trajectory."""

    exit_code = 2


class MotionAborted(DockctlError):
    """Motion stopped by e-stop, fault, underrun or a monitor.

    ``alarm``: a line the operator must not miss (a lift not held after the stop), or None.
    """

    exit_code = 3
    alarm: str | None = None


class BusError(DockctlError):
    """The bus or a drive could not be reached."""

    exit_code = 4
