"""The SDO side of a drive: python-canopen's ``SdoServer`` hooks and every object write.

A mixin of ``Drive``. ``SdoServer`` calls ``node.get_data`` / ``node.set_data`` and
``network.send_message``; a write, by SDO or by the drive itself (``write_object``), runs
the object's hook: a mode change, the controlword, a scaling object, heartbeat times, the
interpolation period (only a supported one, docs/protocol.md §4), fault injection, the
e-stop latch (only ever cleared, §11). PDO parameters take effect at the next NMT Start (§5).
"""

from __future__ import annotations

from canopen.objectdictionary.datatypes import NUMBER_TYPES
from canopen.sdo import SdoAbortedError

from dockctl.protocol import objects as od
from dockctl.protocol.timing import SUPPORTED_PERIODS_US
from dockctl.virtual_axes.drive_objects import SCALING_KEYS, SUPPORTED_QUICK_STOP_OPTIONS
from dockctl.virtual_axes.objects import ABORT_CANNOT_MAP, ABORT_INVALID_VALUE, int_value, mappable
from dockctl.virtual_axes.process_data import _LIVE_KEYS

_NUMERIC = frozenset(NUMBER_TYPES)


class ObjectWrites:
    """SDO server hooks and object writes with their hooks; mixed into ``Drive``."""

    # ================================================================= SDO server hooks
    # SdoServer calls node.get_data / node.set_data and network.send_message.
    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        self._send(can_id, bytes(data))

    def _find(self, index: int, subindex: int):
        var = self.store.vars.get((index, subindex))
        if var is None:
            if any(k[0] == index for k in self.store.vars):
                raise SdoAbortedError(0x06090011)  # sub-index does not exist
            raise SdoAbortedError(0x06020000)  # object does not exist
        return var

    def get_data(self, index: int, subindex: int, check_readable: bool = False) -> bytes:
        var = self._find(index, subindex)
        if check_readable and not var.readable:
            raise SdoAbortedError(0x06010001)
        if (index, subindex) in _LIVE_KEYS:
            self._refresh_live()
        return var.encode_raw(self.values[(index, subindex)])

    def set_data(
        self, index: int, subindex: int, data: bytes, check_writable: bool = False
    ) -> None:
        var = self._find(index, subindex)
        if check_writable and not var.writable:
            raise SdoAbortedError(0x06010002)
        if var.data_type in _NUMERIC and 8 * len(data) != len(var):
            raise SdoAbortedError(0x06070010)  # length does not match
        self.write_object(index, subindex, var.decode_raw(data))

    # ================================================================= object writes
    def write_object(self, index: int, subindex: int, value) -> None:
        """Write one object as an SDO download would (hooks run, checks apply).

        Raises:
            SdoAbortedError: the value is refused (an unmappable object in a mapping, an
                unknown fault-injection sub-index).
        """
        key = (index, subindex)
        is_map = (
            od.RPDO_MAP_BASE <= index < od.RPDO_MAP_BASE + od.PDO_COUNT
            or od.TPDO_MAP_BASE <= index < od.TPDO_MAP_BASE + od.PDO_COUNT
        )
        if is_map and subindex and not mappable(self.store, int(value)):
            raise SdoAbortedError(ABORT_CANNOT_MAP)
        if index == od.MODES_OF_OPERATION:
            if not self._on_mode(int(value)):
                raise SdoAbortedError(ABORT_INVALID_VALUE)  # a mode this drive does not have
            self.values[key] = value
            return
        if index == od.QUICK_STOP_OPTION_CODE and int(value) not in SUPPORTED_QUICK_STOP_OPTIONS:
            raise SdoAbortedError(ABORT_INVALID_VALUE)  # docs/protocol.md §4: 2 or 6
        if index == od.INTERPOLATION_TIME_PERIOD and subindex:
            self._check_period(subindex, int(value))
        if key == (od.ESTOP_LATCH, od.ESTOP_LATCH_CAUSE):
            if int(value) != 0:
                raise SdoAbortedError(ABORT_INVALID_VALUE)  # only cleared (§11), never set
            self._clear_estop_latch()
            return
        previous = self.values.get(key)
        self.values[key] = value
        if key in SCALING_KEYS:
            self._on_scaling(key, int(value), previous)
        elif index == od.CONTROLWORD:
            self._on_controlword(int(value))
        elif index == od.PRODUCER_HEARTBEAT_TIME:
            self.heartbeat.configure(int(value), self.drive_ticks)
        elif index == od.CONSUMER_HEARTBEAT_TIME and subindex == 1:
            self.consumer.configure(int(value))
            self.routes_changed = True
        elif index == od.COB_ID_SYNC:
            self.routes_changed = True
        elif index == od.FAULT_INJECTION:
            self._on_fault_injection(subindex, value)
        elif index == od.INTERPOLATION_DATA_CONFIGURATION and subindex == od.IP_BUFFER_CLEAR:
            if int(value) == 0:
                self.ip.clear()
        elif index in (od.INTERPOLATION_TIME_PERIOD, od.INTERPOLATION_DATA_CONFIGURATION):
            self._configure_ip()
        # PDO parameters take effect at the next NMT Start (docs/protocol.md §5)

    def _check_period(self, subindex: int, value: int) -> None:
        """A write of 0x60C2:01 or :02 is refused when the period it gives (with the other
        sub-index as it is) is not one this drive supports (docs/protocol.md §4)."""
        v = self.values
        units = int_value(v, (od.INTERPOLATION_TIME_PERIOD, od.INTERPOLATION_TIME_UNITS))
        index = int_value(v, (od.INTERPOLATION_TIME_PERIOD, od.INTERPOLATION_TIME_INDEX))
        if subindex == od.INTERPOLATION_TIME_UNITS:
            units = value
        else:
            index = value
        if not -6 <= index <= -1 or round(units * 10 ** (index + 6)) not in SUPPORTED_PERIODS_US:
            raise SdoAbortedError(ABORT_INVALID_VALUE)

    def _configure_ip(self) -> None:
        v = self.values
        units = int_value(v, (od.INTERPOLATION_TIME_PERIOD, od.INTERPOLATION_TIME_UNITS), 4)
        index = int_value(v, (od.INTERPOLATION_TIME_PERIOD, od.INTERPOLATION_TIME_INDEX), -3)
        period_us = round(units * 10 ** (index + 6))
        size = int_value(v, (od.INTERPOLATION_DATA_CONFIGURATION, od.IP_BUFFER_ACTUAL_SIZE), 512)
        self.ip.configure(max(self.tick_us, period_us), max(1, size))
