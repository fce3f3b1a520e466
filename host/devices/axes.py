"""The eight drives together: connect, configure, enable, home, profile moves, e-stop.

SDO traffic stays on the calling thread (python-canopen's SDO client has no lock); PDOs go
through :class:`dockctl.host.devices.drive.RemoteDrive`. Object indices come from protocol/.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from importlib import resources

import canopen
from dockctl.host.devices.configure import SdoAccess, Setting, apply, set_interpolation_period
from dockctl.host.devices.drive import Feedback, RemoteDrive
from dockctl.host.devices.settings import AxesSettings, HomingSpec
from dockctl.host.errors import BusError, MotionAborted
from dockctl.host.transport.clock import wall_time_s
from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import (
    CW_NEW_SETPOINT,
    SW_HOMED,
    SW_HOMING_ATTAINED,
    SW_HOMING_ERROR,
    SW_SETPOINT_ACKNOWLEDGE,
    SW_TARGET_REACHED,
    Command,
    OpMode,
    State,
    state_from_statusword,
)
from dockctl.protocol.cobid import HOST_NODE_ID
from dockctl.protocol.emcy import EmcyCode, EmcyReport, HomingFailure, describe_emcy
from dockctl.protocol.errors import DecodeError
from dockctl.protocol.frames import Heartbeat, NmtCommand, NmtCommandSpecifier, NmtState
from dockctl.protocol.joints import JOINTS
from dockctl.protocol.timing import DEFAULT_SYNC_CYCLE_US

logger = logging.getLogger(__name__)

EDS_PATH = str(resources.files("dockctl.protocol") / "kyct_drive.eds")
SDO_TIMEOUT_S = 1.0
SDO_RETRIES = 3
#: Host heartbeat periods listened to for another master before the first frame is sent.
MASTER_LISTEN_PERIODS = 3


def _sdo_error(drive: RemoteDrive, what: str, err: Exception) -> BusError:
    return BusError(f"{drive.joint} (node {drive.node_id}): SDO {what} failed: {err}")


class Axes:
    """The eight remote drives of J1..J8.

    Args:
        link: the CAN link (a canopen Network).
        settings: the drives' settings (node ids, strokes, homing, heartbeats, timeouts).
        on_emcy: receive-thread callback for every EMCY.
        on_feedback: receive-thread callback for every feedback frame.
    """

    def __init__(
        self,
        link: canopen.Network,
        settings: AxesSettings,
        on_emcy: Callable[[RemoteDrive, EmcyReport], None] | None = None,
        on_feedback: Callable[[RemoteDrive, Feedback], None] | None = None,
    ) -> None:
        self.link = link
        self.settings = settings
        if len(settings.strokes_mm_deg) != len(JOINTS):
            raise ValueError("Axes needs the half-stroke of every joint (0x607D)")
        self.drives: list[RemoteDrive] = []
        self.nodes: list[canopen.RemoteNode] = []
        for j, node_id in enumerate(settings.node_ids):
            self.drives.append(RemoteDrive(link, JOINTS[j].name, node_id, JOINTS[j].scaling,
                                           on_emcy=on_emcy, on_feedback=on_feedback))
        self._hb_stop = threading.Event()
        self.host_heartbeat_started_s: float | None = None  # wall s of the first one sent
        self._hb_thread: threading.Thread | None = None
        self.host_heartbeat_paused = threading.Event()  # test hook: a host stall of heartbeats

    # ---- host heartbeat ---------------------------------------------------------------------
    def start_host_heartbeat(self) -> None:
        """Produce the host heartbeat (node 0x7F) that every drive watches (0x1016)."""
        if self._hb_thread is not None:
            return
        frame = Heartbeat(HOST_NODE_ID, NmtState.OPERATIONAL).encode()
        period = self.settings.host_heartbeat_period_s

        def run() -> None:
            while not self._hb_stop.wait(period):
                if not self.host_heartbeat_paused.is_set():
                    try:
                        self.link.send_message(*frame)
                    except BusError as err:
                        logger.error("host heartbeat: %s", err)
        self.host_heartbeat_started_s = wall_time_s()
        self.link.send_message(*frame)
        self._hb_thread = threading.Thread(target=run, name="host-heartbeat", daemon=True)
        self._hb_thread.start()

    def stop_host_heartbeat(self) -> None:
        self._hb_stop.set()
        if self._hb_thread is not None:
            self._hb_thread.join(timeout=1.0)
            self._hb_thread = None

    # ---- connection -------------------------------------------------------------------------
    def wait_heartbeats(self, timeout_s: float | None = None) -> None:
        """Wait until every drive's heartbeat has been seen.

        Raises:
            BusError: naming the drives not heard.
        """
        timeout_s = self.settings.connect_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            missing = [d for d in self.drives if d.heartbeat_frame_s is None]
            if not missing:
                return
            time.sleep(0.01)
        names = ", ".join(f"{d.joint} (node {d.node_id})" for d in missing)
        raise BusError(f"no heartbeat from {names} within {timeout_s:g} s")

    def attach_nodes(self) -> None:
        """Create the SDO clients (python-canopen RemoteNodes from the EDS) once."""
        if self.nodes:
            return
        for d in self.drives:
            node = self.link.add_node(d.node_id, EDS_PATH) if d.node_id not in self.link \
                else self.link[d.node_id]
            # python-canopen's 0.3 s / 1 retry is tight for a loaded host on udp_multicast
            node.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT_S
            node.sdo.MAX_RETRIES = SDO_RETRIES
            self.nodes.append(node)

    def read_status(self) -> list[dict]:
        """Passive status of every drive by SDO (works in PRE-OPERATIONAL, where no PDO flows).

        Returns:
            One dict per joint: statusword, CiA 402 state, homed, position (mm/deg), error code.
        """
        self.attach_nodes()
        rows = []
        for d, node in zip(self.drives, self.nodes, strict=True):
            try:
                sw = int(node.sdo[od.STATUSWORD].raw)
                counts = int(node.sdo[od.POSITION_ACTUAL_VALUE].raw)
                code = int(node.sdo[od.ERROR_CODE].raw)
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
                raise _sdo_error(d, "status read", err) from err
            try:
                state = state_from_statusword(sw).value
            except DecodeError:
                state = f"statusword 0x{sw:04X}"
            try:
                fault = EmcyCode(code).name
            except ValueError:
                fault = f"0x{code:04X}"
            rows.append({"joint": d.joint, "node_id": d.node_id,
                         "nmt": d.nmt_state.name if d.nmt_state else None,
                         "cia402": state, "homed": bool(sw & SW_HOMED),
                         f"position_{d.unit}": d.scaling.from_counts(counts),
                         "last_fault": fault})
        return rows

    def connect(self) -> None:
        """Heartbeats of all eight, no other master, identity check (before configuration).

        The host listens before it sends anything: a bus on which another host's heartbeat,
        NMT or SYNC is heard belongs to that host (a running dock), and this one refuses to
        touch the drives (only ``status`` and ``estop`` may run beside it).

        Raises:
            BusError: a drive not heard, another master on the bus, a drive not a KYCT drive.
        """
        started = time.monotonic()
        self.wait_heartbeats()
        time.sleep(max(0.0, MASTER_LISTEN_PERIODS * self.settings.host_heartbeat_period_s
                       - (time.monotonic() - started)))
        foreign = self.link.foreign_master
        if foreign is not None:
            raise BusError(f"another host is driving this bus ({foreign.what} heard): "
                           "refusing to command the drives; only status and estop may run "
                           "beside it")
        self.start_host_heartbeat()
        self.attach_nodes()
        for d, node in zip(self.drives, self.nodes, strict=True):
            try:
                vendor = node.sdo[od.IDENTITY][od.IDENTITY_VENDOR_ID].raw
                device_type = node.sdo[od.DEVICE_TYPE].raw
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
                raise _sdo_error(d, "identity read", err) from err
            if vendor != od.KYCT_VENDOR_ID or device_type != od.DEVICE_TYPE_CIA402_STEPPER:
                raise BusError(f"{d.joint} (node {d.node_id}) is not a KYCT CiA 402 drive "
                               f"(vendor 0x{vendor:08X}, device type 0x{device_type:08X})")

    def drive_settings(self, j: int) -> list[Setting]:
        """What joint ``j``'s drive must hold before it is enabled (docs/protocol.md §12)."""
        joint, d, st = JOINTS[j], self.drives[j], self.settings
        ident = joint.identity
        stroke = d.scaling.to_counts(st.strokes_mm_deg[j])
        out = [
            Setting(od.IDENTITY, od.IDENTITY_VENDOR_ID, ident.vendor_id, "vendor id", True),
            Setting(od.IDENTITY, od.IDENTITY_PRODUCT_CODE, ident.product_code, "product code",
                    True),
            Setting(od.IDENTITY, od.IDENTITY_REVISION, ident.revision, "revision", True),
        ]
        out += [Setting(index, sub, value, "scaling")
                for (index, sub), value in joint.scaling.objects().items()]
        out += [
            Setting(od.SOFTWARE_POSITION_LIMIT, od.SOFTWARE_POSITION_LIMIT_MIN, -stroke,
                    "software position limit (min)"),
            Setting(od.SOFTWARE_POSITION_LIMIT, od.SOFTWARE_POSITION_LIMIT_MAX, stroke,
                    "software position limit (max)"),
            # 6: ramp, then stay in QUICK STOP ACTIVE, energised. Every drive holds after a
            # stop; the host itself releases the joints without hold_after_stop once it has
            # seen them stand still. A drive that lost its host keeps holding.
            Setting(od.QUICK_STOP_OPTION_CODE, 0, 6, "quick stop option code"),
            Setting(od.PRODUCER_HEARTBEAT_TIME, 0, round(st.drive_heartbeat_period_s * 1000),
                    "producer heartbeat time"),
            Setting(od.CONSUMER_HEARTBEAT_TIME, 1,
                    HOST_NODE_ID << 16 | round(st.host_heartbeat_timeout_s * 1000),
                    "consumer heartbeat time (host)"),
            Setting(od.FOLLOWING_ERROR_WINDOW, 0,
                    d.scaling.to_counts(st.following_error_mm_deg[j]), "following error window"),
            # docs/protocol.md §9, host rule 1: buffer >= lookahead + margin, TPDO1 each
            # period, SYNC cycle.
            Setting(od.INTERPOLATION_DATA_CONFIGURATION, od.IP_BUFFER_ACTUAL_SIZE,
                    st.buffer_slots, "interpolation buffer size"),
            Setting(od.TPDO_COMM_BASE, od.PDO_COMM_EVENT_TIMER,
                    max(1, round(st.stream_period_s * 1000)), "TPDO1 event timer"),
            Setting(od.COMMUNICATION_CYCLE_PERIOD, 0, DEFAULT_SYNC_CYCLE_US, "SYNC cycle"),
        ]
        return out

    def configure(self) -> None:
        """Check identity, write and read back every setting of every drive (before enable).

        Raises:
            BusError: naming the drive, the object, the expected and the found value.
        """
        for j, (d, node) in enumerate(zip(self.drives, self.nodes, strict=True)):
            access = SdoAccess(JOINTS[j], node, d.node_id, SDO_TIMEOUT_S)
            written = apply(access, self.drive_settings(j))
            written += set_interpolation_period(access, self.settings.stream_period_us)
            logger.debug("%s configured: %s", d.joint, ", ".join(written) or "as it was")

    def read_brakes(self) -> None:
        """Read every drive's holding brake (0x2050:01 fitted, :02 engage time) by SDO.

        A drive without the object (SDO abort) has no brake the host can count on.

        Raises:
            BusError: a drive did not answer.
        """
        for d, node in zip(self.drives, self.nodes, strict=True):
            try:
                brake = node.sdo[od.HOLDING_BRAKE]
                d.brake_fitted = bool(brake[od.HB_FITTED].raw)
                d.brake_engage_s = int(brake[od.HB_ENGAGE_TIME_MS].raw) / 1000.0
            except canopen.SdoAbortedError:
                d.brake_fitted, d.brake_engage_s = False, 0.0
            except canopen.SdoCommunicationError as err:
                raise _sdo_error(d, "holding brake read (0x2050)", err) from err

    def nmt(self, command: NmtCommandSpecifier) -> None:
        """Broadcast an NMT command to all nodes."""
        self.link.send_message(*NmtCommand(command, 0).encode())

    def start(self) -> None:
        """NMT start all; wait until every heartbeat says OPERATIONAL."""
        self.nmt(NmtCommandSpecifier.START)
        for d in self.drives:
            d.wait_for(lambda x: x.nmt_state is NmtState.OPERATIONAL, self.settings.state_timeout_s,
                       "OPERATIONAL heartbeat")

    # ---- CiA 402 ------------------------------------------------------------------------------
    def _all(self, command: Command, mode: OpMode, want: State, drives=None) -> None:
        drives = self.drives if drives is None else drives
        for d in drives:
            d.send_control(command.value, mode)
        for d in drives:
            d.wait_for(lambda x: x.state is want, self.settings.state_timeout_s, want.value)

    def enable(self, mode: OpMode) -> None:
        """Bring all drives to OPERATION ENABLED in ``mode`` (CiA 402 transitions 15, 2, 3, 4).

        Raises:
            BusError: a drive did not reach a state in time.
        """
        for d in self.drives:
            if d.state in (State.FAULT, None) or d.statusword is None:
                d.send_control(0, mode)
                d.send_control(Command.FAULT_RESET.value, mode)  # transition 15 (rising edge)
        for d in self.drives:
            d.wait_for(lambda x: x.state is not None and x.state is not State.FAULT,
                       self.settings.state_timeout_s, "fault reset")
        stopped = [d for d in self.drives if d.state is State.QUICK_STOP_ACTIVE]
        held = [d for j, d in enumerate(self.drives)
                if d in stopped and self.settings.hold_after_stop[j]]
        if held:  # a lift holding the segment: straight back to enabled (16), never released
            self._all(Command.ENABLE_OPERATION, mode, State.OPERATION_ENABLED, held)
        released = [d for d in stopped if d not in held]
        if released:  # e.g. left by a heartbeat loss: transition 12 first (no SHUTDOWN there)
            self._all(Command.DISABLE_VOLTAGE, mode, State.SWITCH_ON_DISABLED, released)
        # Drives already enabled (a holding lift among them) are never shut down on the way:
        # transition 8 would switch their power stage off.
        rest = [d for d in self.drives if d.state is not State.OPERATION_ENABLED]
        if rest:
            self._all(Command.SHUTDOWN, mode, State.READY_TO_SWITCH_ON, rest)  # transition 2
            self._all(Command.SWITCH_ON, mode, State.SWITCHED_ON, rest)  # transition 3
            self._all(Command.ENABLE_OPERATION, mode, State.OPERATION_ENABLED, rest)  # 4
        self.set_mode(mode)

    def set_mode(self, mode: OpMode, drives: Sequence[RemoteDrive] | None = None) -> None:
        """Change mode of operation while enabled; waits for 0x6061 to follow."""
        drives = self.drives if drives is None else drives
        for d in drives:
            d.send_control(Command.ENABLE_OPERATION.value, mode)
        for d in drives:
            d.wait_for(lambda x: x.op_mode is mode, self.settings.state_timeout_s,
                       f"mode {mode.name}")

    def alive(self, d: RemoteDrive) -> bool:
        """Whether the drive's heartbeat is fresh in bus time (a lost drive gets no SDO)."""
        return self.link.clock.age_s(d.heartbeat_frame_s) <= self.settings.heartbeat_timeout_s

    @property
    def buffer_slots(self) -> int:
        """The interpolation buffer size written to every drive (0x60C4:02)."""
        return self.settings.buffer_slots

    def buffered_setpoints(self) -> list[int]:
        """Setpoints each drive holds in its ip buffer (0x60C4:04, by SDO), J1..J8."""
        out = []
        for d, node in zip(self.drives, self.nodes, strict=True):
            try:
                out.append(int(node.sdo[od.INTERPOLATION_DATA_CONFIGURATION]
                               [od.IP_BUFFER_POSITION].raw))
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
                raise _sdo_error(d, "ip buffer read (0x60C4:04)", err) from err
        return out

    def disable(self, hold: Sequence[bool] = ()) -> list[str]:
        """Controlword disable voltage by SDO to every live drive not held; returns those.

        Works in PRE-OPERATIONAL. ``hold[j]`` true keeps joint ``j`` in QUICK STOP ACTIVE
        (holding torque: a lift must not drop).
        """
        released = []
        for j, (d, node) in enumerate(zip(self.drives, self.nodes, strict=True)):
            if j < len(hold) and hold[j]:
                continue
            if not self.alive(d):
                logger.warning("%s: heartbeat lost, not disabled by SDO", d.joint)
                continue
            try:
                node.sdo[od.CONTROLWORD].raw = Command.DISABLE_VOLTAGE.value
                released.append(d.joint)
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
                logger.error("%s: disable after e-stop failed: %s", d.joint, err)
        return released

    # ---- homing and profile moves ----------------------------------------------------------
    def write_homing(self, j: int, spec: HomingSpec) -> None:
        """0x6098, 0x6099, 0x609A, 0x607C of joint ``j`` by SDO (BaseNode402 never does)."""
        d, node = self.drives[j], self.nodes[j]
        s = d.scaling
        try:
            node.sdo[od.HOMING_METHOD].raw = spec.method.value
            node.sdo[od.HOMING_SPEEDS][od.HOMING_SPEED_SEARCH_SWITCH].raw = \
                s.velocity_to_counts(spec.search_speed_mm_deg_s)
            node.sdo[od.HOMING_SPEEDS][od.HOMING_SPEED_SEARCH_ZERO].raw = \
                s.velocity_to_counts(spec.latch_speed_mm_deg_s)
            node.sdo[od.HOMING_ACCELERATION].raw = s.velocity_to_counts(spec.acceleration_mm_deg_s2)
            node.sdo[od.HOME_OFFSET].raw = s.to_counts(spec.offset_mm_deg)
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            raise _sdo_error(d, "homing parameters", err) from err

    def home_group(self, joints: Sequence[int], abort: threading.Event,
                   check: Callable[[], None] | None = None) -> None:
        """Home the joints of one group together (CiA 402 homing mode 6).

        Raises:
            MotionAborted: a joint reported a homing error or timed out (named), or ``abort``.
        """
        drives = [self.drives[j] for j in joints]
        for j in joints:
            self.write_homing(j, self.settings.homing[j])
        self.set_mode(OpMode.HOMING, drives)
        started_s = wall_time_s()
        for d in drives:
            d.send_control(Command.ENABLE_OPERATION.value | CW_NEW_SETPOINT, OpMode.HOMING)
        self._wait_homing_started(drives, started_s, check)
        timeout = max(self.settings.homing[j].timeout_s for j in joints)
        deadline = time.monotonic() + timeout
        done: set[str] = set()
        try:
            while len(done) < len(drives):
                if check is not None:
                    check()  # monitors (heartbeat loss, trips) while homing
                if abort.is_set():
                    raise MotionAborted("homing aborted")
                for d in drives:
                    sw = d.statusword or 0
                    if d.joint in done:
                        continue
                    if sw & SW_HOMING_ERROR or d.state is State.FAULT:
                        raise MotionAborted(f"homing {d.joint} failed: {self._homing_reason(d)}")
                    if sw & SW_HOMING_ATTAINED and sw & SW_TARGET_REACHED:
                        done.add(d.joint)
                if time.monotonic() > deadline:
                    left = [d.joint for d in drives if d.joint not in done]
                    raise MotionAborted(f"homing {', '.join(left)} failed: not done within "
                                        f"{timeout:g} s")
                time.sleep(0.005)
        finally:
            for d in drives:
                d.send_control(Command.ENABLE_OPERATION.value, OpMode.HOMING)

    def _wait_homing_started(self, drives: Sequence[RemoteDrive], started_s: float,
                             check: Callable[[], None] | None = None) -> None:
        """Wait until each drive shows, in a frame sent after the start, that this homing runs.

        A drive that was homed before still reports "homing attained" (bit 12) and "target
        reached" (bit 10) until it has processed the rising bit 4; acting on those bits would
        read the previous homing's result (docs/protocol.md §10). The monitors run meanwhile
        (``check``): a drive set that dies here is a heartbeat loss, not a late acknowledgement.

        Raises:
            MotionAborted: a drive did not acknowledge within the state timeout.
        """
        def started(x: RemoteDrive) -> bool:
            fb = x.feedback
            if fb is None or fb.frame_s <= started_s:
                return False
            return not fb.statusword & SW_HOMING_ATTAINED or bool(fb.statusword & SW_HOMING_ERROR)
        deadline = time.monotonic() + self.settings.state_timeout_s
        while True:
            if check is not None:
                check()
            waiting = [d for d in drives if not started(d)]
            if not waiting:
                return
            if time.monotonic() > deadline:
                d = waiting[0]
                raise MotionAborted(f"homing {d.joint} failed: {d.joint} (node {d.node_id}): no "
                                    f"homing start acknowledged within "
                                    f"{self.settings.state_timeout_s:g} s")
            time.sleep(0.005)

    @staticmethod
    def _homing_reason(d: RemoteDrive) -> str:
        e = d.last_emcy
        if e is None:
            return "homing error reported (statusword bit 13)"
        if e.code is EmcyCode.HOMING_FAILED:
            try:
                return HomingFailure(e.detail).name.lower().replace("_", " ")
            except ValueError:
                return f"homing error, detail {e.detail}"
        return describe_emcy(e.code).replace("(0x", "(EMCY 0x", 1)

    def profile_move(self, targets: dict[int, float], velocities: dict[int, float],
                     abort: threading.Event, timeout_s: float,
                     check: Callable[[], None] | None = None) -> None:
        """Profile-position (mode 1) move of some joints, started together.

        Args:
            targets: joint index -> position, mm/deg.
            velocities: joint index -> profile velocity, mm/s or deg/s (> 0).

        Raises:
            MotionAborted: a fault, ``abort``, or not reached in ``timeout_s``.
        """
        drives = [self.drives[j] for j in targets]
        self.set_mode(OpMode.PROFILE_POSITION, drives)
        for j in targets:
            self.drives[j].send_target(targets[j], velocities[j])
        for d in drives:
            d.send_control(Command.ENABLE_OPERATION.value | CW_NEW_SETPOINT,
                           OpMode.PROFILE_POSITION)
        for d in drives:
            d.wait_for(lambda x: bool((x.statusword or 0) & SW_SETPOINT_ACKNOWLEDGE)
                       or x.state is State.FAULT, self.settings.state_timeout_s,
                       "set-point acknowledge")
        for d in drives:
            d.send_control(Command.ENABLE_OPERATION.value, OpMode.PROFILE_POSITION)
        deadline = time.monotonic() + timeout_s
        time.sleep(2 * self.settings.stream_period_s)
        while True:
            if check is not None:
                check()  # monitors (heartbeat loss, trips) and /scene while moving
            if abort.is_set():
                raise MotionAborted("move aborted")
            faulted = [d for d in drives if d.state is not State.OPERATION_ENABLED]
            if faulted:
                d = faulted[0]
                raise MotionAborted(f"{d.joint} left OPERATION ENABLED during move "
                                    f"({d.state.value if d.state else '?'}, "
                                    f"{describe_emcy(d.error_code)})")
            if all((d.statusword or 0) & SW_TARGET_REACHED and d.position is not None
                   and abs(d.position - targets[j]) < 0.05 for j, d in zip(targets, drives)):
                return
            if time.monotonic() > deadline:
                raise MotionAborted(f"profile move not finished within {timeout_s:g} s")
            time.sleep(0.005)

    def positions(self) -> list[float]:
        """The last feedback position of every joint, mm/deg.

        Raises:
            BusError: a drive has sent no feedback yet.
        """
        out = []
        for d in self.drives:
            if d.position is None:
                raise BusError(f"{d.joint}: no position feedback yet")
            out.append(d.position)
        return out

    def close(self) -> None:
        self.stop_host_heartbeat()
        for d in self.drives:
            d.close()
