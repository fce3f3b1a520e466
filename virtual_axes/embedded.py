"""The ``embedded`` backend: the eight virtual drives inside the calling process.

Registered as the ``dockctl.backends`` entry point ``embedded``, so the host can run with no
hardware without importing ``virtual_axes``::

    backend = EmbeddedBackend()            # or EmbeddedBackend(config_path="axes.yaml")
    bus_kwargs = backend.start()           # {'interface': 'virtual', 'channel': 'dockctl-…'}
    bus = can.Bus(**bus_kwargs)            # the host's own end of the same virtual bus
    ...
    backend.faults.pause_heartbeat("J3")   # fault injection (virtual_axes.drive_set.Faults)
    backend.true_position("J1")            # ground truth, mm / degrees
    backend.stop()

or as a context manager (``with EmbeddedBackend() as bus_kwargs: ...``). Starting lowers the
process's GIL switch interval to 0.5 ms (if it was larger) so that the drive thread wakes on
time next to the host's threads, and publishes the true joints for the virtual tracker
(virtual_axes/segment_truth.py: a file named by ``DOCKCTL_VIRTUAL_JOINTS_FILE``, inherited by
every measurement command this process starts).
"""

from __future__ import annotations

import sys
import uuid
from pathlib import Path
from typing import Any

from dockctl.virtual_axes.drive_set import DriveSet, Faults
from dockctl.virtual_axes.errors import NotRunningError
from dockctl.virtual_axes.segment_truth import TruthPublisher

#: GIL switch interval set (if larger) when the drives start in the host's process
SWITCH_INTERVAL_S = 0.0005


class EmbeddedBackend:
    """Eight virtual KYCT drives on a fresh python-can ``virtual`` channel in this process.

    Args:
        config_path: YAML drive configuration (None: built-in KYCT defaults).
        channel: the virtual channel name (None: a unique ``dockctl-<hex>``).
    """

    def __init__(self, config_path: str | Path | None = None, channel: str | None = None) -> None:
        self.config_path = config_path
        self.channel = channel or f"dockctl-{uuid.uuid4().hex[:12]}"
        self.drive_set: DriveSet | None = None
        self.truth: TruthPublisher | None = None

    def start(self) -> dict[str, Any]:
        """Start the drives; returns the python-can ``Bus`` kwargs of the host's end.

        Raises:
            virtual_axes.errors.ConfigError: invalid configuration.
        """
        if self.drive_set is None:
            # the drive thread shares the GIL with the host: 5 ms switches would make its
            # wake-ups late (docs/testing.md); 0.5 ms is what the standalone process uses too
            if sys.getswitchinterval() > SWITCH_INTERVAL_S:
                sys.setswitchinterval(SWITCH_INTERVAL_S)
            self.drive_set = DriveSet(
                {"interface": "virtual", "channel": self.channel},
                config=None if self.config_path is None else str(self.config_path),
            )
            self.drive_set.start()
            self.truth = TruthPublisher(self.drive_set.true_positions)
            self.truth.start()
        return self.bus_kwargs

    @property
    def bus_kwargs(self) -> dict[str, Any]:
        """python-can ``Bus`` kwargs for the host (``receive_own_messages`` off).

        Raises:
            DriveLoopCrashed: the drives were started and their loop died.
        """
        if self.drive_set is not None:
            self.drive_set.check_alive()
        return {"interface": "virtual", "channel": self.channel, "receive_own_messages": False}

    def stop(self) -> None:
        """Stop the drives and close their end of the bus. Idempotent."""
        if self.truth is not None:
            self.truth.stop()
            self.truth = None
        if self.drive_set is not None:
            self.drive_set.stop()
            self.drive_set = None

    def _running(self) -> DriveSet:
        """The running drives.

        Raises:
            NotRunningError: not started.
            DriveLoopCrashed: the drive loop thread died (the drives are silent).
        """
        if self.drive_set is None:
            raise NotRunningError("EmbeddedBackend is not started")
        self.drive_set.check_alive()
        return self.drive_set

    def check_alive(self) -> None:
        """Raise ``DriveLoopCrashed`` if the drives' loop died (or NotRunningError)."""
        self._running()

    @property
    def faults(self) -> Faults:
        """The fault-injection API of the running drives."""
        return self._running().faults

    def true_position(self, joint: str | int) -> float:
        """Ground truth of one joint, mm (linear) or degrees (rotary)."""
        return self._running().true_position(joint)

    def true_positions(self) -> dict[str, float]:
        return self._running().true_positions()

    def __enter__(self) -> dict[str, Any]:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
