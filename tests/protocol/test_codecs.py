"""Strict codecs: round trips, canonical re-encoding, arbitrary bytes raise only DecodeError."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from protocol_strategies import MESSAGES, messages

from dockctl import protocol as p
from dockctl.protocol.errors import DecodeError, EncodeError


def test_every_message_type_has_a_strategy() -> None:
    assert set(MESSAGES) == set(p.MESSAGE_TYPES)


@settings(max_examples=400, deadline=None)
@given(messages)
def test_decode_encode_round_trip(message: p.Message) -> None:
    can_id, data = p.encode(message)
    assert 0 <= can_id <= 0x7FF and len(data) <= 8
    assert p.decode(can_id, data) == message


@settings(max_examples=3000, deadline=None)
@given(st.integers(0, 0x7FF), st.binary(max_size=8))
def test_arbitrary_frames_raise_only_decode_error(can_id: int, data: bytes) -> None:
    try:
        message = p.decode(can_id, data)
    except DecodeError:
        return
    # whatever decodes is canonical: it re-encodes to the same bytes
    assert p.encode(message) == (can_id, data)


@settings(max_examples=300, deadline=None)
@given(messages, st.binary(min_size=1, max_size=3))
def test_wrong_length_is_a_decode_error(message: p.Message, extra: bytes) -> None:
    can_id, data = p.encode(message)
    for bad in (data + extra, data[:-1]):
        if len(bad) == len(data) or len(bad) > 8:
            continue
        if isinstance(message, p.Sync) and len(bad) in (0, 1):
            continue  # SYNC has two legal lengths
        with pytest.raises(DecodeError):
            p.decode(can_id, bad)


@pytest.mark.parametrize(
    ("can_id", "data", "why"),
    [
        (0x000, b"\x03\x00", "unknown NMT command"),
        (0x000, b"\x01\x80", "NMT node id 128"),
        (0x080, b"\x00", "SYNC counter 0"),
        (0x080, b"\xf1", "SYNC counter 241"),
        (0x701, b"\x85", "heartbeat with a toggle bit"),
        (0x701, b"\x01", "unknown NMT state"),
        (0x081, bytes.fromhex("10430817820000"), "EMCY of 7 bytes"),
        (0x081, bytes.fromhex("01ff910100000000"), "statusword of no state"),
        (0x201, bytes.fromhex("0f0003"), "unsupported mode 3"),
        (0x301, bytes.fromhex("00000000000002"), "reserved setpoint flag"),
        (0x281, bytes.fromhex("37020701"), "TPDO2 of 4 bytes"),
        (0x181, bytes.fromhex("0000000001000000"), "statusword 0x0001"),
        (0x481, bytes(8), "TPDO4 disabled"),
        (0x501, bytes(8), "RPDO4 disabled"),
        (0x100, bytes(6), "TIME not used"),
        (0x780, b"\x05", "node id 0"),
        (0x601, bytes.fromhex("2198600004000000"), "segmented download"),
        (0x601, bytes.fromhex("2f98600013ff0000"), "padding not zero"),
        (0x581, bytes.fromhex("4141600000000000"), "upload response not expedited"),
        (0x601, bytes.fromhex("4041600001000000"), "upload request with data"),
        (0x181, bytes(9), "nine bytes"),
        (0x800, b"", "29-bit id"),
    ],
)
def test_strict_rejections(can_id: int, data: bytes, why: str) -> None:
    with pytest.raises(DecodeError):
        p.decode(can_id, data)


@pytest.mark.parametrize(
    "build",
    [
        lambda: p.SetpointPdo(1, 2**31, 0),
        lambda: p.SetpointPdo(1, 0, 65536),
        lambda: p.SetpointPdo(0, 0, 0),
        lambda: p.SetpointPdo(128, 0, 0),
        lambda: p.SetpointPdo(1, 0, 0, 1),  # type: ignore[arg-type]
        lambda: p.SetpointPdo(1, 1.5, 0),  # type: ignore[arg-type]
        lambda: p.SetpointPdo(1, True, 0),  # type: ignore[arg-type]
        lambda: p.FeedbackPdo(1, 0, 0x0001, 0),
        lambda: p.ControlPdo(1, 0x10000, p.OpMode.HOMING),
        lambda: p.ControlPdo(1, 0, 6),  # type: ignore[arg-type]
        lambda: p.Sync(0),
        lambda: p.NmtCommand(p.NmtCommandSpecifier.START, 128),
        lambda: p.Emcy(1, p.EmcyCode.NO_ERROR, 256, 0x40),
        lambda: p.Emcy(1, 0x10000, 0x09, 0x40),
        lambda: p.Emcy(1, -1, 0x09, 0x40),
        lambda: p.Emcy(1, "0x4310", 0x09, 0x40),  # type: ignore[arg-type]
        lambda: p.StatusPdo(1, 0x40, p.OpMode.NO_MODE, 0x10000),
        lambda: p.SdoRequest(1, p.SdoRequestKind.DOWNLOAD, 0x6040, 0, b""),
        lambda: p.SdoRequest(1, p.SdoRequestKind.DOWNLOAD, 0x6040, 0, b"12345"),
        lambda: p.SdoRequest(1, p.SdoRequestKind.UPLOAD, 0x6040, 0, b"1"),
        lambda: p.SdoResponse(1, p.SdoResponseKind.ABORT, 0x6040, 0, b"", 2**32),
    ],
)
def test_out_of_range_fields_raise_encode_error(build) -> None:
    with pytest.raises(EncodeError):
        build()


def test_encode_rejects_foreign_objects() -> None:
    with pytest.raises(EncodeError):
        p.encode((0x181, b""))  # type: ignore[arg-type]


def test_decode_accepts_bytearray_and_rejects_str() -> None:
    assert p.decode(0x080, bytearray(b"\x05")) == p.Sync(5)
    with pytest.raises(DecodeError):
        p.decode(0x080, "x")  # type: ignore[arg-type]


def test_errors_form_one_tree() -> None:
    for kind in (p.DecodeError, p.EncodeError, p.ScalingError):
        assert issubclass(kind, p.ProtocolError)
        assert issubclass(kind, ValueError)


def test_estop_is_one_broadcast_frame() -> None:
    assert p.encode(p.ESTOP) == (0x000, b"\x80\x00")


def test_an_emcy_code_this_drive_does_not_define_decodes_as_its_int() -> None:
    """CiA 301 0x4310 (excess temperature): any code is an error, known or not."""
    emcy = p.decode(0x083, bytes.fromhex("104309178202000000")[:8])
    assert emcy == p.Emcy(3, 0x4310, 0x09, 0x0217 | 0x8000, 0x0002, 0)
    assert emcy.code == 0x4310 and not isinstance(emcy.code, p.EmcyCode)
    assert p.encode(emcy) == (0x083, bytes.fromhex("1043091782020000"))
    assert p.describe_emcy(emcy.code) == "temperature error 0x4310 (not a KYCT code)"
    status = p.decode(0x283, bytes.fromhex("3702071043"))
    assert status.error_code == 0x4310


def test_a_known_code_given_as_int_is_the_member() -> None:
    emcy = p.Emcy(1, 0x9000, 0x11, 0x8217, 258, 0x80)
    assert emcy.code is p.EmcyCode.NETWORK_ESTOP
    assert emcy == p.Emcy(1, p.EmcyCode.NETWORK_ESTOP, 0x11, 0x8217, 258, 0x80)
    assert p.encode(emcy) == (0x081, bytes.fromhex("0090111782020180"))


@pytest.mark.parametrize(
    ("code", "text"),
    [
        (p.EmcyCode.HOST_HEARTBEAT_LOST, "host heartbeat lost (0x8130)"),
        (0x7305, "encoder glitch (0x7305)"),
        (0x4310, "temperature error 0x4310 (not a KYCT code)"),
        (0x2310, "current error 0x2310 (not a KYCT code)"),
        (0x3210, "voltage error 0x3210 (not a KYCT code)"),
        (0x5000, "device hardware error 0x5000 (not a KYCT code)"),
        (0x5530, "reserved error 0x5530 (not a KYCT code)"),
        (0xF001, "additional functions error 0xF001 (not a KYCT code)"),
        (0xF100, "reserved error 0xF100 (not a KYCT code)"),
        (0x6100, "device software error 0x6100 (not a KYCT code)"),
        (0x8110, "monitoring error 0x8110 (not a KYCT code)"),
        (0x9001, "external error 0x9001 (not a KYCT code)"),
        (0x1000, "generic error 0x1000 (not a KYCT code)"),
        (0xFF7E, "device specific error 0xFF7E (not a KYCT code)"),
        (0x00FF, "unclassified error 0x00FF (not a KYCT code)"),
        (0xA000, "reserved error 0xA000 (not a KYCT code)"),
    ],
)
def test_describe_emcy_names_codes_and_cia301_classes(code, text: str) -> None:
    assert p.describe_emcy(code) == text
