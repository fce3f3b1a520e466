"""protocol.emcy.decode: every 8-byte EMCY decodes, its code counts whatever its other bytes."""

from __future__ import annotations

import pytest

from dockctl.protocol import emcy
from dockctl.protocol.cia402 import State
from dockctl.protocol.errors import DecodeError
from dockctl.protocol.frames import Emcy


def test_a_kyct_emcy_decodes_with_its_statusword_slot_and_detail() -> None:
    cid, data = Emcy(3, emcy.EmcyCode.NETWORK_ESTOP, 0x11, 0x0637, 258, 0x80).encode()
    report = emcy.decode(cid, data)
    assert report.node_id == 3 and report.code is emcy.EmcyCode.NETWORK_ESTOP
    assert report.is_error and report.kyct
    assert (report.statusword, report.slot, report.detail) == (0x0637, 258, 0x80)
    assert report.data() == data


@pytest.mark.parametrize("manufacturer", ["ffffffffff", "48000000aa", "ff00ff00ff"])
def test_an_emcy_whose_bytes_are_no_kyct_statusword_still_carries_its_error(
        manufacturer: str) -> None:
    data = bytes.fromhex("104309" + manufacturer)  # 0x4310 temperature, register 0x09
    with pytest.raises(DecodeError):
        Emcy.decode(0x81, data)  # the drive's own layout refuses it ...
    report = emcy.decode(0x81, data)  # ... the receiver's decoder does not
    assert report.code == 0x4310 and report.is_error and not report.kyct
    assert report.statusword is None and report.manufacturer == bytes.fromhex(manufacturer)
    assert "temperature" in emcy.describe_emcy(report.code)


def test_error_reset_is_no_error_whatever_its_bytes() -> None:
    report = emcy.decode(0x85, bytes.fromhex("0000" + "00" + "ffffffffff"))
    assert report.code is emcy.EmcyCode.NO_ERROR and not report.is_error


def test_a_kyct_statusword_gives_its_state() -> None:
    cid, data = Emcy(1, emcy.EmcyCode.MOTOR_BLOCKED, 0x21, 0x0608).encode()
    report = emcy.decode(cid, data)
    from dockctl.protocol.cia402 import state_from_statusword

    assert state_from_statusword(report.statusword) is State.FAULT


@pytest.mark.parametrize("can_id, data", [(0x80, bytes(8)), (0x181, bytes(8)),
                                          (0x81, bytes(7)), (0x81, bytes(9))])
def test_what_is_no_emcy_frame_is_refused(can_id: int, data: bytes) -> None:
    with pytest.raises(DecodeError):
        emcy.decode(can_id, data)
