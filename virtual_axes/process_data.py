"""The process-data side of a drive: PDOs, SYNC, EMCY and the live objects behind them.

A mixin of ``Drive`` (docs/protocol.md §5, §9 rule 11, §10). PDOs are compiled from their
communication and mapping objects at NMT Start (``dockctl.virtual_axes.objects``); a TPDO packs only its
own live objects, so the drive tick stays cheap.
"""

from __future__ import annotations

import logging
import operator
import struct
from collections.abc import Callable
from typing import Any

from dockctl.protocol import objects as od
from dockctl.protocol.emcy import ERROR_REGISTER, EmcyCode
from dockctl.protocol.frames import NmtState
from dockctl.protocol.timing import sync_counter_steps
from dockctl.virtual_axes.objects import CompiledPdo, compile_pdo, int_value

logger = logging.getLogger(__name__)

# TODO(protocol request 4, commit "docs/virtual_axes.md: measured figures"): protocol.frames
# keeps this layout private (_EMCY); the drive packs it itself to skip per-frame validation.
_EMCY = struct.Struct("<HBHHB")

K_CONTROLWORD = (od.CONTROLWORD, 0)
K_STATUSWORD = (od.STATUSWORD, 0)
K_TARGET = (od.TARGET_POSITION, 0)
K_MODES = (od.MODES_OF_OPERATION, 0)
K_MODES_DISPLAY = (od.MODES_OF_OPERATION_DISPLAY, 0)
K_POSITION_ACTUAL = (od.POSITION_ACTUAL_VALUE, 0)
K_VELOCITY_ACTUAL = (od.VELOCITY_ACTUAL_VALUE, 0)
K_FOLLOWING_ERROR = (od.FOLLOWING_ERROR_ACTUAL_VALUE, 0)
K_ERROR_CODE = (od.ERROR_CODE, 0)
K_ERROR_REGISTER = (od.ERROR_REGISTER, 0)
K_IP_POSITION = (od.INTERPOLATION_DATA_RECORD, od.INTERPOLATION_DATA_POSITION)
K_TAG_SLOT = (od.SETPOINT_TAG, od.SETPOINT_TAG_SLOT)
K_TAG_FLAGS = (od.SETPOINT_TAG, od.SETPOINT_TAG_FLAGS)
K_PERIOD_COUNTER = (od.DRIVE_PERIOD_COUNTER, 0)
K_DRIVE_CLOCK = (od.DRIVE_CLOCK, 0)
K_DIGITAL_INPUTS = (od.DIGITAL_INPUTS, 0)
K_SYNC_CYCLE = (od.COMMUNICATION_CYCLE_PERIOD, 0)
K_BRAKE_ENGAGED = (od.HOLDING_BRAKE, od.HB_ENGAGED)
K_TRUE_POSITION = (od.AXIS_PHYSICS, od.AP_TRUE_POSITION_COUNTS)

_LIVE_KEYS = frozenset(
    {
        K_STATUSWORD,
        K_MODES_DISPLAY,
        K_POSITION_ACTUAL,
        K_VELOCITY_ACTUAL,
        K_FOLLOWING_ERROR,
        K_ERROR_CODE,
        K_ERROR_REGISTER,
        K_PERIOD_COUNTER,
        K_DRIVE_CLOCK,
        K_DIGITAL_INPUTS,
        K_BRAKE_ENGAGED,
        K_TRUE_POSITION,
        (od.INTERPOLATION_DATA_CONFIGURATION, od.IP_BUFFER_POSITION),
        (od.ESTOP_LATCH, od.ESTOP_LATCH_AGE_MS),
    }
) | {(od.IP_DIAGNOSTICS, s) for s in range(1, 6)}


#: objects that change all the time: a TPDO carrying one is sent by its timer only
#: TODO(protocol request 1): docs/protocol.md §5 does not yet state this rule.
_PROCESS_VALUES = frozenset(
    {K_POSITION_ACTUAL, K_VELOCITY_ACTUAL, K_FOLLOWING_ERROR, K_PERIOD_COUNTER, K_DRIVE_CLOCK}
)


def _digital_inputs(drive: Any) -> int:
    p = drive.physics
    return (
        (od.DI_NEGATIVE_LIMIT_SWITCH if p.neg_limit else 0)
        | (od.DI_POSITIVE_LIMIT_SWITCH if p.pos_limit else 0)
        | (od.DI_HOME_SWITCH if p.home_switch else 0)
    )


_I32 = (-(2**31), 2**31 - 1)
#: live objects that are attributes of the drive (``_value_``, the member's plain attribute,
#: not ``.value``: the enum property costs a Python call on every tick)
_LIVE_ATTRIBUTES = {
    K_STATUSWORD: "statusword",
    K_MODES_DISPLAY: "mode._value_",
    K_VELOCITY_ACTUAL: "velocity_actual",
    K_FOLLOWING_ERROR: "following_error",
    K_ERROR_CODE: "error_code._value_",
}
#: how each live object is read from the drive's state
_LIVE_GETTERS: dict[tuple[int, int], Callable[[Any], int]] = {
    **{key: operator.attrgetter(name) for key, name in _LIVE_ATTRIBUTES.items()},
    K_POSITION_ACTUAL: lambda d: d.physics.raw_counts + d.offset_counts,
    K_ERROR_REGISTER: lambda d: ERROR_REGISTER[d.error_code],
    K_PERIOD_COUNTER: lambda d: d.ip.period_counter & 0xFFFF,
    K_DRIVE_CLOCK: lambda d: (d.drive_ticks * d.tick_us) & 0xFFFF_FFFF,
    K_DIGITAL_INPUTS: _digital_inputs,
    K_BRAKE_ENGAGED: lambda d: 1 if d.physics.brake.engaged else 0,
    K_TRUE_POSITION: lambda d: round(d.physics.true_position_au * d.physics.counts_per_au),
    (od.IP_DIAGNOSTICS, od.IP_DIAG_BUFFER_FILL): lambda d: len(d.ip.queue),
    (od.IP_DIAGNOSTICS, od.IP_DIAG_NEXT_SLOT): lambda d: d.ip.next_slot & 0xFFFF,
    (od.IP_DIAGNOSTICS, od.IP_DIAG_APPLIED_SLOT): lambda d: d.ip.applied_slot & 0xFFFF,
    (od.IP_DIAGNOSTICS, od.IP_DIAG_DISCARDED): lambda d: d.ip.discarded & 0xFFFF_FFFF,
    (od.IP_DIAGNOSTICS, od.IP_DIAG_SYNC_ERROR_US): lambda d: max(
        _I32[0], min(_I32[1], d.ip.sync_error_us)
    ),
    (od.INTERPOLATION_DATA_CONFIGURATION, od.IP_BUFFER_POSITION): lambda d: len(d.ip.queue),
    (od.ESTOP_LATCH, od.ESTOP_LATCH_AGE_MS): operator.attrgetter("estop_latch_age_ms"),
}


def _change_readers(keys: tuple) -> tuple[Callable[[Any], Any], Callable[[dict], Any] | None]:
    """What a TPDO's bytes are a function of: ``(live, other)``, its live values read from
    the drive (one ``attrgetter`` where they are all attributes) and its other mapped values
    read from the object values (``None`` if it has none)."""
    live = [k for k in keys if k in _LIVE_GETTERS]
    other = [k for k in keys if k not in _LIVE_GETTERS]
    if all(k in _LIVE_ATTRIBUTES for k in live):
        read_live = operator.attrgetter(*(_LIVE_ATTRIBUTES[k] for k in live)) if live else None
    else:
        getters = tuple(_LIVE_GETTERS[k] for k in live)

        def read_live(drive: Any) -> tuple:
            return tuple(get(drive) for get in getters)

    if read_live is None:

        def read_live(drive: Any) -> tuple:
            return ()

    return read_live, operator.itemgetter(*other) if other else None


class ProcessData:
    """RPDO/TPDO, SYNC and EMCY handling; mixed into ``virtual_axes.drive.Drive``."""

    def _on_sync(self, can_id: int, data: bytes, timestamp: float) -> None:
        if len(data) > 1:
            self._malformed(can_id, data)  # SYNC carries no data or a 1-byte counter
            return
        if self.nmt_state is NmtState.STOPPED:
            return
        counter = data[0] if len(data) == 1 and 1 <= data[0] <= 240 else None
        arrival = self.arrival_tick()
        started = self.ip.on_sync(arrival)
        if started is not None:
            self.fault(started.code, slot=started.slot)
        if self.ip.start_tick is not None:
            self._align(counter, arrival, fresh=self.ip.start_tick == arrival + 1)
        if self.nmt_state is not NmtState.OPERATIONAL or not self.tpdos:
            return
        self._refresh_live()
        self._syncs += 1
        for pdo in self.tpdos:
            ttype = pdo.transmission_type
            if 1 <= ttype <= 240 and self._syncs % ttype == 0:
                self._send_pdo(pdo)
            elif ttype == 0:
                self._send_pdo(pdo, only_if_changed=True)

    _syncs = 0

    def _align(self, counter: int | None, arrival: int, fresh: bool) -> None:
        """SYNC j after the start SYNC is due at motion time j × 0x1006 (docs §9 rule 11)."""
        if fresh:
            self._sync_counter = counter
            self._syncs_since_start = 0
            return
        if counter is not None and self._sync_counter is not None:
            self._syncs_since_start += sync_counter_steps(self._sync_counter, counter)
        else:
            self._syncs_since_start += 1
        self._sync_counter = counter
        cycle_us = int_value(self.values, K_SYNC_CYCLE)
        arrival_us = (arrival + 1 - self.ip.start_tick) * self.tick_us
        self.ip.sync_error_us = arrival_us - self._syncs_since_start * cycle_us

    def _on_rpdo(self, can_id: int, data: bytes, timestamp: float) -> None:
        pdo = self.rpdos.get(can_id)
        if pdo is None or self.nmt_state is not NmtState.OPERATIONAL:
            return
        if len(data) != pdo.codec.size:
            self._malformed(can_id, data)  # CiA 301: a PDO of the wrong length is not processed
            return
        values = pdo.codec.unpack_from(data)
        keys = pdo.keys
        store = self.values
        if K_MODES in keys:
            mode = values[keys.index(K_MODES)]
            if not self._on_mode(mode):
                return  # unsupported mode: the whole frame is discarded
        for key, value in zip(keys, values):
            store[key] = value
        if K_CONTROLWORD in keys:
            self._on_controlword(store[K_CONTROLWORD])
        if K_IP_POSITION in keys:
            slot = store[K_TAG_SLOT] if K_TAG_SLOT in keys else None
            flags = store[K_TAG_FLAGS] if K_TAG_FLAGS in keys else 0
            self._on_setpoint(store[K_IP_POSITION], slot, flags)
        if self.tpdos:
            self._change_pdos()

    # ================================================================= PDOs
    def _compile_pdos(self) -> None:
        self.rpdos = {}
        self.tpdos = []
        for n in range(od.PDO_COUNT):
            for comm, mapping, is_rpdo in (
                (od.RPDO_COMM_BASE + n, od.RPDO_MAP_BASE + n, True),
                (od.TPDO_COMM_BASE + n, od.TPDO_MAP_BASE + n, False),
            ):
                try:
                    pdo = compile_pdo(self.store, comm, mapping, n + 1)
                except ValueError as err:
                    logger.warning("node %d: %s", self.node_id, err)
                    continue
                if not pdo.valid:
                    continue
                pdo.process_values = bool(_PROCESS_VALUES.intersection(pdo.keys))
                pdo.live_keys = tuple(k for k in pdo.keys if k in _LIVE_GETTERS)
                pdo.live_items = tuple((k, _LIVE_GETTERS[k]) for k in pdo.live_keys)
                pdo.read_live, pdo.read_other = _change_readers(pdo.keys)
                if is_rpdo:
                    self.rpdos[pdo.cob_id] = pdo
                else:
                    self.tpdos.append(pdo)
        self._pdo_sent = {}
        self._pdo_sent_tick = {}
        self.routes_changed = True

    def _send_pdo(self, pdo: CompiledPdo, only_if_changed: bool = False) -> None:
        data = pdo.pack(self.values)
        if only_if_changed and self._pdo_sent.get(pdo.number) == data:
            return
        self._pdo_sent[pdo.number] = data
        self._pdo_sent_tick[pdo.number] = self.drive_ticks
        self._send(pdo.cob_id, data)

    _tpdo_plan: tuple[list, tuple, tuple] = ([], (), ())

    def _tpdo_schedule(self) -> tuple[list, tuple, tuple]:
        """``(tpdos, timer, change)`` for the current ``self.tpdos`` list: the event-timer
        TPDOs with their period in ticks and the send-on-change TPDOs, worked out once per
        compiled set (not on every tick)."""
        plan = self._tpdo_plan
        if plan[0] is not self.tpdos:
            timer = tuple(
                (pdo, max(1, pdo.event_timer_ms * 1000 // self.tick_us))
                for pdo in self.tpdos
                if pdo.transmission_type >= 254 and pdo.event_timer_ms
            )
            change = tuple(
                pdo
                for pdo in self.tpdos
                if pdo.transmission_type >= 254 and not pdo.process_values
            )
            plan = self._tpdo_plan = (self.tpdos, timer, change)
        return plan

    def _timer_pdos(self) -> None:
        """Event-driven TPDOs (type 254/255) with an event timer, every 0x18xx:05 ms of the
        drive clock, phased to the stream's start SYNC (docs/protocol.md §5)."""
        phase = self.ip.ticks_since_phase
        plan = self._tpdo_plan
        if plan[0] is not self.tpdos:
            plan = self._tpdo_schedule()
        for pdo, period_ticks in plan[1]:
            if phase % period_ticks == 0:
                values = self.values
                for key, get in pdo.live_items:
                    values[key] = get(self)
                self._send_pdo(pdo)

    def _change_pdos(self) -> None:
        """Event-driven TPDOs that carry no process value (position, velocity, counters) are
        also sent as soon as their data change: after every tick and every received frame,
        within the inhibit time 0x18xx:03 (TPDO2, docs/protocol.md §5)."""
        now = self.drive_ticks
        values = self.values
        sent = self._pdo_sent
        plan = self._tpdo_plan
        if plan[0] is not self.tpdos:
            plan = self._tpdo_schedule()
        for pdo in plan[2]:
            if pdo.inhibit_100us:
                last = self._pdo_sent_tick.get(pdo.number)
                if last is not None and (now - last) * self.tick_us < pdo.inhibit_100us * 100:
                    continue
            # the bytes are a function of these values: if they and the last bytes sent are
            # what the previous check saw, packing would give those bytes again (no send)
            state = pdo.read_live(self)
            if pdo.read_other is not None:
                state = (state, pdo.read_other(values))
            last_sent = sent.get(pdo.number)
            if last_sent is not None and last_sent is pdo.checked_sent and state == pdo.checked:
                continue
            for key, get in pdo.live_items:
                values[key] = get(self)
            data = pdo.pack(values)
            if last_sent != data:
                sent[pdo.number] = data
                self._pdo_sent_tick[pdo.number] = now
                self._send(pdo.cob_id, data)
            pdo.checked = state
            pdo.checked_sent = sent[pdo.number]

    # ================================================================= EMCY
    def _emcy(self, code: EmcyCode, detail: int = 0, slot: int | None = None) -> None:
        """Send an EMCY (docs §10): code, error register, statusword, slot, detail."""
        self.emcy_log.append((self.drive_ticks, code, detail))
        del self.emcy_log[:-64]
        if self.nmt_state is NmtState.STOPPED:
            return
        slot_value = self.ip.period_counter if slot is None else slot
        data = _EMCY.pack(
            code.value, ERROR_REGISTER[code], self.statusword, slot_value & 0xFFFF, detail & 0xFF
        )
        self._send(0x80 + self.node_id, data)

    # ================================================================= live objects
    def _refresh_live(self, keys=None) -> None:
        """Copy the live values (statusword, positions, counters …) into the object values:
        all of them, or only ``keys`` (a PDO's, so the tick stays cheap)."""
        v = self.values
        for key in _LIVE_KEYS if keys is None else keys:
            v[key] = _LIVE_GETTERS[key](self)
