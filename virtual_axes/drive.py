"""One virtual KYCT drive: CANopen slave (CiA 301) with the CiA 402 profile, on the drive tick.

Per drive: NMT slave, heartbeat producer (0x1017) and consumer (0x1016), SDO server
(python-canopen ``SdoServer`` on the drive's ``ObjectStore``), EMCY producer and PDOs compiled
from the mapping objects at every NMT Start (docs/protocol.md §3, §5). The SDO hooks and object
writes are ``object_writes``; the CiA 402 side is ``application`` (state machine reactions),
``modes`` and ``fault_reactions`` (faults, stop ramps, monitors). Units: drive
counts (protocol.scaling), counts/s, counts/s²; time in drive ticks.

The drive is driven by ``DriveLoop``: ``routes()`` tells which COB-IDs it listens to,
``tick()`` runs once per drive tick. Everything here runs in the loop's one thread.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from canopen.sdo.server import SdoServer

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import OpMode, State
from dockctl.protocol.emcy import EmcyCode
from dockctl.protocol.frames import NmtCommandSpecifier, NmtState
from dockctl.virtual_axes.application import Cia402Application
from dockctl.virtual_axes.cia402 import StateMachine
from dockctl.virtual_axes.drive_config import AxisConfig
from dockctl.virtual_axes.drive_objects import DriveObjects, InjectedCrash
from dockctl.virtual_axes.interpolation import InterpolationBuffer
from dockctl.virtual_axes.nmt import COMMAND_TO_STATE, HeartbeatConsumer, HeartbeatProducer
from dockctl.virtual_axes.objects import (
    CompiledPdo,
    ObjectStore,
    int_value,
    load_object_dictionary,
)
from dockctl.virtual_axes.object_writes import ObjectWrites
from dockctl.virtual_axes.physics import AxisPhysics
from dockctl.virtual_axes.process_data import ProcessData
from dockctl.virtual_axes.ramp import brake

logger = logging.getLogger(__name__)

#: the motor is energised and follows the demand (StateMachine.power_enabled, as a tuple for
#: the tick: identity comparisons, no enum hashing)
_POWERED = (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE)
_ABORT_COMMANDS = {
    NmtCommandSpecifier.STOP.value,
    NmtCommandSpecifier.ENTER_PRE_OPERATIONAL.value,
    NmtCommandSpecifier.RESET_NODE.value,
    NmtCommandSpecifier.RESET_COMMUNICATION.value,
}


class Drive(ObjectWrites, ProcessData, DriveObjects, Cia402Application):
    """A simulated KYCT axis drive.

    Args:
        axis: the joint's mechanics and node ID.
        send: ``send(can_id, data)`` onto the bus (the loop's).
        tick_hz: drive tick rate.
        host_node_id: the node whose heartbeat 0x1016:01 watches by default.
    """

    def __init__(
        self,
        axis: AxisConfig,
        send: Callable[[int, bytes], None],
        tick_hz: int,
        host_node_id: int = 0x7F,
    ) -> None:
        self.axis = axis
        self.host_node_id = host_node_id
        self.node_id = axis.node_id
        self.tick_hz = tick_hz
        self.tick_s = 1.0 / tick_hz
        self.tick_us = round(1e6 / tick_hz)
        self._bus_send = send
        self.store = ObjectStore(load_object_dictionary(self.node_id), self.node_id)
        self.values = self.store.values
        self.object_dictionary = self.store.object_dictionary
        self.physics = AxisPhysics(axis, self.tick_s, self._scaling().counts_per_unit)
        self._set_monitor_thresholds()
        self.sdo = SdoServer(0x600 + self.node_id, 0x580 + self.node_id, self)
        self.sdo.network = self  # SdoServer only calls network.send_message
        self.heartbeat = HeartbeatProducer(self._send, self.node_id, self.tick_us)
        self.consumer = HeartbeatConsumer(self.tick_us)
        self.routes_changed = True
        self.muted = False
        self._mute_pending = False
        self.crash_pending = False
        self.online = False  # set by DriveSet.start: frames go out from then on
        #: drive ticks due but not yet run while a frame is handled (set by the loop owner)
        self.pending_ticks: Callable[[], int] = lambda: 0
        self.drive_ticks = 0  # since power-up
        self.power_ups = 0
        self.emcy_log: list[tuple[int, EmcyCode, int]] = []  # (drive tick, code, detail)
        #: received frames dropped for a wrong length (CiA 301 leaves them unprocessed)
        self.malformed_frames = 0
        self._power_up()

    # ================================================================= power-up and resets
    def _power_up(self) -> None:
        """Power-on or reset node: every object to its default, steppers forget their place."""
        self.power_ups += 1
        self.store.reset(0x0000, 0xFFFF)
        if self.power_ups > 1:
            # the counter comes up at an arbitrary value; the mechanics have not moved
            seed = (self.axis.power_up_counts * 7919 + self.power_ups * 104729) % (2**21)
            self.physics.set_unit(self._scaling().counts_per_unit)  # the default scaling
            self._set_monitor_thresholds()
            self.physics.power_up(seed - 2**20)
        self.drive_ticks = 0
        self.sm = StateMachine()
        self.ip = InterpolationBuffer(self.tick_us)
        self._reset_application()
        self._velocity_raw = self.physics.raw_counts
        self._reset_communication()
        self.sm.initialised()  # transition 1: self-test done
        self._refresh_live()

    def _reset_communication(self) -> None:
        self.store.reset(0x1000, 0x1FFF)
        self._apply_axis_objects()
        entry = int_value(self.values, (od.CONSUMER_HEARTBEAT_TIME, 1))
        if entry and (entry >> 16) & 0x7F != self.host_node_id:
            self.values[(od.CONSUMER_HEARTBEAT_TIME, 1)] = self.host_node_id << 16 | entry & 0xFFFF
        self.nmt_state = NmtState.PRE_OPERATIONAL
        self.tpdos: list[CompiledPdo] = []
        self.rpdos: dict[int, CompiledPdo] = {}
        self._pdo_sent: dict[int, bytes] = {}
        self._pdo_sent_tick: dict[int, int] = {}
        self._sync_counter: int | None = None
        self._syncs_since_start = 0
        self.heartbeat.configure(
            int_value(self.values, (od.PRODUCER_HEARTBEAT_TIME, 0)), self.drive_ticks
        )
        self.consumer.configure(int_value(self.values, (od.CONSUMER_HEARTBEAT_TIME, 1)))
        self.routes_changed = True
        self._configure_ip()
        if self.online and not self.muted:
            self.heartbeat.boot_up()

    def arrival_tick(self) -> int:
        """The drive tick a frame being handled now arrived by (the loop may be behind)."""
        return self.drive_ticks + self.pending_ticks()

    def power_cycle(self) -> None:
        """Fault API: node reset / power loss (un-homes the axis; the mechanics stay put)."""
        self._power_up()

    # ================================================================= routes
    def routes(self) -> dict[int, Callable[[int, bytes, float], None]]:
        """COB-ID -> handler of every frame this drive listens to (none while muted)."""
        if self.muted:
            return {}
        routes: dict[int, Callable] = {0x000: self._on_nmt, 0x600 + self.node_id: self._on_sdo}
        routes[int_value(self.values, (od.COB_ID_SYNC, 0), 0x80) & 0x7FF] = self._on_sync
        if self.consumer.cob_id is not None:
            routes[self.consumer.cob_id] = self._on_host_heartbeat
        if self.nmt_state is NmtState.OPERATIONAL:
            for cob in self.rpdos:
                routes[cob] = self._on_rpdo
        return routes

    def transmit_ids(self) -> set[int]:
        """COB-IDs this drive sends on (the loop drops them when they come back)."""
        ids = {0x80 + self.node_id, 0x580 + self.node_id, 0x700 + self.node_id}
        for comm in range(od.TPDO_COMM_BASE, od.TPDO_COMM_BASE + od.PDO_COUNT):
            ids.add(int_value(self.values, (comm, od.PDO_COMM_COB_ID)) & 0x7FF)
        return ids

    def _send(self, can_id: int, data: bytes) -> None:
        if not self.muted:
            self._bus_send(can_id, data)

    # ================================================================= received frames
    def _malformed(self, can_id: int, data: bytes) -> None:
        self.malformed_frames += 1
        logger.debug("node %d: dropped 0x%03X with %d bytes", self.node_id, can_id, len(data))

    def _on_sdo(self, can_id: int, data: bytes, timestamp: float) -> None:
        if len(data) != 8:
            self._malformed(can_id, data)  # an SDO frame has 8 bytes (CiA 301 §7.2.4.3)
            return
        if self.nmt_state is NmtState.STOPPED:
            return  # no SDO in STOPPED (CiA 301)
        if self.sdo._index is None:
            # python-canopen 2.4's SdoServer.abort() packs the index of the last request: with
            # none yet (a first frame with an invalid command specifier) it raised struct.error
            # and ended the drive loop; an abort then names the frame's own object
            self.sdo._index, self.sdo._subindex = int.from_bytes(data[1:3], "little"), data[3]
        self.sdo.on_request(can_id, data, timestamp)
        if self.tpdos:
            self._change_pdos()

    def _on_nmt(self, can_id: int, data: bytes, timestamp: float) -> None:
        if len(data) != 2:
            self._malformed(can_id, data)
            return
        if data[1] not in (0, self.node_id):
            return
        command = data[0]
        stop = NmtCommandSpecifier.STOP.value
        if (
            command in _ABORT_COMMANDS
            and self.nmt_state is not NmtState.STOPPED
            and command != stop
        ):
            # the e-stop: whatever the NMT state, before the state changes (docs §3, §11)
            self._abort_connection(EmcyCode.NETWORK_ESTOP, command)
        elif command in _ABORT_COMMANDS:
            self._abort_connection_silently()  # a STOPPED drive sends no EMCY
        if command == NmtCommandSpecifier.RESET_NODE.value:
            self._power_up()
            return
        if command == NmtCommandSpecifier.RESET_COMMUNICATION.value:
            self._reset_communication()
            return
        new_state = COMMAND_TO_STATE.get(command)
        if new_state is None or new_state is self.nmt_state:
            return
        self.nmt_state = new_state
        self.routes_changed = True
        if new_state is NmtState.OPERATIONAL:
            self._compile_pdos()
            self._refresh_live()
            for pdo in self.tpdos:  # TPDO2 once at once: the host learns the state
                if not pdo.process_values and pdo.transmission_type >= 254:
                    self._send_pdo(pdo)
        else:
            self.rpdos = {}
            self.tpdos = []

    def _abort_connection_silently(self) -> None:
        """A STOPPED drive cannot send EMCY; it still stops."""
        muted, self.muted = self.muted, True
        try:
            self._abort_connection(EmcyCode.NETWORK_ESTOP)
        finally:
            self.muted = muted

    def _on_host_heartbeat(self, can_id: int, data: bytes, timestamp: float) -> None:
        if len(data) != 1:
            self._malformed(can_id, data)  # not a heartbeat: it does not feed the monitor
            return
        self.consumer.received(self.arrival_tick())

    # ================================================================= the tick
    def tick(self, loop_ticks: int) -> None:
        """One drive tick: state reactions, the active mode, physics, monitors, TPDOs."""
        if self.crash_pending:
            self.crash_pending = False
            raise InjectedCrash(f"node {self.node_id}: crash injected")
        if self._mute_pending:
            self._mute_pending = False
            self.muted = True
            self.routes_changed = True
        if self.muted:
            return  # a dead node: nothing moves, nothing is sent
        self.drive_ticks += 1
        now = self.drive_ticks
        state = self.sm.state
        self.ip.tick(now)
        if state is State.OPERATION_ENABLED:
            mode = self.mode
            if mode is OpMode.INTERPOLATED_POSITION:
                self._tick_ip()
            elif mode is OpMode.PROFILE_POSITION:
                self._tick_profile_position()
            elif mode is OpMode.HOMING:
                self._tick_homing()
            else:
                self.demand, self.demand_velocity, _ = brake(
                    self.demand, self.demand_velocity, self._quick_stop_decel(), self.tick_s
                )
        elif state is State.QUICK_STOP_ACTIVE or state is State.FAULT_REACTION_ACTIVE:
            self._tick_stop(state)
        physics = self.physics
        if self.ramp_down and state in (State.SWITCHED_ON, State.READY_TO_SWITCH_ON):
            # transitions 5 and 8: stop at 0x6084, then switch the power stage off
            decel = float(max(1, int_value(self.values, (od.PROFILE_DECELERATION, 0))))
            self.demand, self.demand_velocity, stopped = brake(
                self.demand, self.demand_velocity, decel, self.tick_s
            )
            physics.tick(self.demand - self.offset_counts)
            self.ramp_down = not stopped
        elif self.sm.state in _POWERED:
            self.ramp_down = False
            physics.tick(self.demand - self.offset_counts)
        else:  # de-energised: the motor makes no steps (whatever the sensor says), the demand
            # follows the axis; a loaded lift back-drives (docs/virtual_axes.md)
            self.ramp_down = False
            physics.idle()
            self.demand = float(physics.raw_counts + self.offset_counts)
            self.demand_velocity = 0.0
        raw = physics.raw_counts
        self.velocity_actual = round((raw - self._velocity_raw) * self.tick_hz)
        self._velocity_raw = raw
        self._monitor()
        if self.consumer.tick(now):
            logger.info("node %d: host heartbeat lost", self.node_id)
            self._abort_connection(EmcyCode.HOST_HEARTBEAT_LOST)
        self.heartbeat.tick(now, self.nmt_state)
        if self.tpdos:
            self._timer_pdos()
            self._change_pdos()

    def true_position(self) -> float:
        """Ground truth: where the carriage/table really is, mm or degrees."""
        return self.physics.true_position_au

    def describe(self) -> str:
        return f"node {self.node_id} {self.physics.describe()}"
