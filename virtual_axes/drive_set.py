"""The eight virtual KYCT drives of one process on one python-can bus, and their fault API.

    >>> from virtual_axes import DriveSet
    >>> with DriveSet({"interface": "virtual", "channel": "demo"}) as drives:
    ...     drives.faults.pause_heartbeat("J3")
    ...     drives.true_position("J1")      # ground truth, mm

Every method of ``Faults`` takes a joint name (``"J1"`` … ``"J8"``) or a node ID and acts at
once, under the drive loop's lock, so a test can inject from its own thread.
"""

from __future__ import annotations

import logging
import socket
from typing import Any, Self

import can

from dockctl.protocol import objects as od
from dockctl.virtual_axes.drive_config import DriveSetConfig, load_config
from dockctl.virtual_axes.drive import Drive
from dockctl.virtual_axes.errors import ConfigError
from dockctl.virtual_axes.runtime import DriveLoop, LoopStats

logger = logging.getLogger(__name__)

#: The only multicast group udp_multicast may use (interface-local, never leaves the host).
LOCAL_UDP_GROUP = "ff11:7079:7468:6f6e:6465:6d6f:6d63:6173"


def open_bus(bus_kwargs: dict[str, Any]) -> can.BusABC:
    """Open a python-can bus, refusing udp_multicast groups other than the local one.

    Raises:
        ConfigError: udp_multicast without the interface-local group or without a port.
    """
    kwargs = dict(bus_kwargs)
    if kwargs.get("interface") == "udp_multicast":
        if kwargs.get("channel") != LOCAL_UDP_GROUP:
            raise ConfigError(
                f"udp_multicast channel must be the interface-local group "
                f"{LOCAL_UDP_GROUP}, got {kwargs.get('channel')!r}"
            )
        if not kwargs.get("port"):
            raise ConfigError("udp_multicast needs an explicit port")
        kwargs.setdefault("receive_own_messages", False)
    if kwargs.get("interface") == "virtual":
        kwargs.setdefault("receive_own_messages", False)
    try:
        bus = can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError) as err:
        raise ConfigError(f"cannot open CAN bus {kwargs}: {err}") from err
    if kwargs.get("interface") == "udp_multicast":
        enlarge_receive_buffer(bus)
    return bus


def enlarge_receive_buffer(bus: can.BusABC, size_bytes: int = 4 << 20) -> None:
    """Best effort: a bigger socket receive buffer for a udp_multicast bus, so a burst of
    frames (a host pre-filling the setpoint buffer) is not dropped by the kernel. The kernel
    caps it at net.core.rmem_max; python-can exposes no option for it."""
    sock = getattr(getattr(bus, "_multicast", None), "_socket", None)
    if sock is None:
        return
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size_bytes)
    except OSError as err:
        logger.info("could not enlarge the udp receive buffer: %s", err)


class Faults:
    """Fault injection into running drives (the Python half; 0x2020 is the CANopen half)."""

    def __init__(self, drive_set: DriveSet) -> None:
        self._set = drive_set
        self._drop: dict[int, int | None] = {}  # cob id -> remaining drops (None: all)
        self._delay_s: dict[int, float] = {}

    def _drive(self, joint: str | int) -> Drive:
        return self._set.drive(joint)

    # ---------------------------------------------------------------- RPDOs
    def drop_rpdos(self, joint: str | int, count: int | None = None, pdo: int = 2) -> None:
        """Drop received RPDO ``pdo`` frames of a joint: ``count`` of them, or all (None)."""
        drive = self._drive(joint)
        with self._set.loop.lock:
            self._drop[self._rpdo_cob(drive, pdo)] = count

    def delay_rpdos(self, joint: str | int, delay_s: float, pdo: int = 2) -> None:
        """Deliver RPDO ``pdo`` frames of a joint ``delay_s`` late (0: no delay)."""
        drive = self._drive(joint)
        with self._set.loop.lock:
            self._delay_s[self._rpdo_cob(drive, pdo)] = float(delay_s)

    def clear_rpdo_faults(self) -> None:
        """Stop dropping and delaying RPDOs of every joint."""
        with self._set.loop.lock:
            self._drop.clear()
            self._delay_s.clear()

    @staticmethod
    def _rpdo_cob(drive: Drive, pdo: int) -> int:
        if not 1 <= pdo <= 4:
            raise ValueError(f"pdo={pdo} must be 1..4")
        return int(drive.values[(od.RPDO_COMM_BASE + pdo - 1, od.PDO_COMM_COB_ID)]) & 0x7FF

    def receive_filter(self, can_id: int, data: bytes) -> float | None:
        """Loop hook: None drops the frame, a delay in s holds it back, 0.0 passes it."""
        if can_id in self._drop:
            remaining = self._drop[can_id]
            if remaining is None:
                return None
            if remaining > 0:
                self._drop[can_id] = remaining - 1
                return None
            del self._drop[can_id]
        delay = self._delay_s.get(can_id, 0.0)
        # the 0x2020 objects, written by SDO, act on RPDO2
        drive = self._set._by_rpdo2.get(can_id)
        if drive is not None:
            if drive.drop_setpoints:
                return None
            delay = max(delay, drive.delay_setpoints_s)
        return delay

    # ---------------------------------------------------------------- heartbeat, muting
    def pause_heartbeat(self, joint: str | int) -> None:
        """The drive stops producing heartbeats (everything else goes on)."""
        with self._set.loop.lock:
            self._drive(joint).heartbeat.paused = True

    def resume_heartbeat(self, joint: str | int) -> None:
        with self._set.loop.lock:
            self._drive(joint).heartbeat.paused = False

    def mute(self, joint: str | int) -> None:
        """The drive stops answering anything and sends nothing (a dead node). The mechanics
        stop where they are."""
        with self._set.loop.lock:
            drive = self._drive(joint)
            drive.muted = True
            drive.routes_changed = True

    def unmute(self, joint: str | int) -> None:
        """The drive comes back as if powered up again (boot-up, un-homed)."""
        with self._set.loop.lock:
            drive = self._drive(joint)
            drive.muted = False
            drive.power_cycle()

    def crash(self, joint: str | int) -> None:
        """The drive loop raises in its next tick (as a bug would): the loop thread ends,
        ``crashed`` names the error, the hosting process must end."""
        with self._set.loop.lock:
            self._drive(joint).crash_pending = True

    def reset_node(self, joint: str | int) -> None:
        """Power loss / node reset: boot-up message, every object to its default, un-homed."""
        with self._set.loop.lock:
            self._drive(joint).power_cycle()

    # ---------------------------------------------------------------- mechanics and sensors
    def stall(self, joint: str | int, duration_s: float) -> None:
        """The motor slips for ``duration_s``: steps are made, the axis does not move."""
        drive = self._drive(joint)
        with self._set.loop.lock:
            drive.physics.inject_stall(round(duration_s * drive.tick_hz))

    def miss_steps(self, joint: str | int, microsteps: int) -> None:
        """The next ``microsteps`` of motion are lost."""
        with self._set.loop.lock:
            self._drive(joint).physics.inject_missed_steps(microsteps)

    def encoder_glitch(self, joint: str | int, counts: int, duration_s: float = 0.0) -> None:
        """Offset the feedback by ``counts`` for ``duration_s`` (0: for good, lost counts)."""
        drive = self._drive(joint)
        with self._set.loop.lock:
            drive.physics.inject_encoder_glitch(counts, round(duration_s * drive.tick_hz))

    def trip_limit(self, joint: str | int, positive: bool, active: bool = True) -> None:
        """Force a limit switch input active (or release it back to the physics)."""
        with self._set.loop.lock:
            self._drive(joint).physics.force_limit(positive, active)


class DriveSet:
    """All virtual drives of one process: bus, loop thread, drives, faults.

    Args:
        bus_kwargs: python-can ``Bus`` arguments (``interface``, ``channel``, ``port`` …).
        config: the drives' configuration (default: the built-in KYCT axes).
        clock: ``"thread"`` (real time) or ``"manual"`` (tests advance with ``step``).
        bus: an already open bus to use instead of ``bus_kwargs`` (the set shuts it down).

    Raises:
        ConfigError: the bus cannot be opened or the configuration is invalid.
    """

    def __init__(
        self,
        bus_kwargs: dict[str, Any] | None = None,
        config: DriveSetConfig | str | None = None,
        clock: str = "thread",
        bus: can.BusABC | None = None,
    ) -> None:
        if isinstance(config, DriveSetConfig):
            self.config = config
        else:
            self.config = load_config(config)
        if bus is None:
            if bus_kwargs is None:
                raise ConfigError("DriveSet needs bus_kwargs or bus")
            bus = open_bus(bus_kwargs)
        self.bus_kwargs = dict(bus_kwargs or {})
        self.loop = DriveLoop(bus, self.config.tick_hz, self.config.wake_period_s, clock)
        self.drives: dict[str, Drive] = {}
        self._by_node: dict[int, Drive] = {}
        try:
            for axis in self.config.axes:
                drive = Drive(axis, self.loop.send, self.config.tick_hz, self.config.host_node_id)
                drive.pending_ticks = self._pending_ticks
                self.drives[axis.name] = drive
                self._by_node[axis.node_id] = drive
                self.loop.add(drive)
        except BaseException:
            bus.shutdown()
            raise
        self._by_rpdo2 = {0x300 + d.node_id: d for d in self._by_node.values()}
        self.faults = Faults(self)
        self.loop.receive_filter = self.faults.receive_filter
        self._started = False

    def _pending_ticks(self) -> int:
        return self.loop.pending_ticks

    # ---------------------------------------------------------------- lifecycle
    def start(self) -> DriveSet:
        """Start the drive thread; every drive sends its boot-up message."""
        if not self._started:
            self._started = True
            self.loop.start()
            with self.loop.lock:
                for drive in self.drives.values():
                    drive.online = True
                    drive.heartbeat.boot_up()
        return self

    def stop(self) -> None:
        """Stop the drive thread and shut the bus down. Idempotent."""
        self.loop.stop()
        self._started = False

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def step(self, ticks: int = 1) -> None:
        """Manual clock only: advance every drive ``ticks`` drive ticks."""
        self.loop.step(ticks)

    def check_alive(self) -> None:
        """Raise ``DriveLoopCrashed`` if the drive loop thread died."""
        self.loop.check_alive()

    # ---------------------------------------------------------------- access
    def drive(self, joint: str | int) -> Drive:
        """The drive of a joint name (``"J3"``) or node ID.

        Raises:
            KeyError: no such joint.
        """
        if isinstance(joint, str):
            return self.drives[joint]
        return self._by_node[joint]

    def true_position(self, joint: str | int) -> float:
        """Ground truth: the joint's physical position, mm (linear) or degrees (rotary)."""
        self.check_alive()
        with self.loop.lock:
            return self.drive(joint).true_position()

    def true_positions(self) -> dict[str, float]:
        """Ground truth of every joint, mm / degrees, by joint name."""
        self.check_alive()
        with self.loop.lock:
            return {name: d.true_position() for name, d in self.drives.items()}

    def stats(self) -> LoopStats:
        """Counters, tick lateness and CPU time of the drive loop."""
        return self.loop.stats()
