"""docs/protocol.md §15: every example frame, byte for byte, mirrored here as messages."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from dockctl import protocol as p
from dockctl.protocol import cia402 as c
from dockctl.protocol.sdo import SdoRequestKind, SdoResponseKind

DOC = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"
S = p.State
R, H = c.SW_REMOTE, c.SW_HOMED
IP = p.OpMode.INTERPOLATED_POSITION
OK = p.EmcyCode.NO_ERROR


def sw(state: p.State, extra: int = 0) -> int:
    return p.statusword_for(state, R | extra)


# (direction, message) in the order of the document
EXPECTED: list[tuple[str, p.Message]] = [
    # boot-up, NMT start, host heartbeat
    ("<", p.Heartbeat(1, p.NmtState.BOOT_UP)),
    (">", p.NmtCommand(p.NmtCommandSpecifier.START, 0)),
    ("<", p.StatusPdo(1, sw(S.SWITCH_ON_DISABLED), p.OpMode.NO_MODE, OK)),
    (">", p.Heartbeat(p.HOST_NODE_ID, p.NmtState.OPERATIONAL)),
    # enable in mode 7
    (">", p.ControlPdo(1, p.Command.SHUTDOWN.value, IP)),
    ("<", p.StatusPdo(1, sw(S.READY_TO_SWITCH_ON, H), IP, OK)),
    (">", p.ControlPdo(1, p.Command.SWITCH_ON.value, IP)),
    ("<", p.StatusPdo(1, sw(S.SWITCHED_ON, H), IP, OK)),
    (">", p.ControlPdo(1, p.Command.ENABLE_OPERATION.value, IP)),
    ("<", p.StatusPdo(1, sw(S.OPERATION_ENABLED, H | c.SW_TARGET_REACHED), IP, OK)),
    # stream
    (">", p.SetpointPdo(1, 0, 0)),
    (">", p.SetpointPdo(1, 0, 1)),
    (">", p.ControlPdo(1, p.Command.ENABLE_OPERATION.value | c.CW_IP_ENABLE, IP)),
    (">", p.Sync(1)),
    (">", p.SetpointPdo(1, 12345, 258)),
    ("<", p.FeedbackPdo(1, 12340, sw(S.OPERATION_ENABLED, H | c.SW_IP_MODE_ACTIVE), 258)),
    (">", p.Sync(2)),
    (">", p.SetpointPdo(1, -250000, 1000, p.SetpointFlags.END)),
    # underrun
    ("<", p.Emcy(1, p.EmcyCode.SETPOINT_UNDERRUN, 0x91, sw(S.FAULT_REACTION_ACTIVE, H), 259)),
    ("<", p.StatusPdo(1, sw(S.FAULT_REACTION_ACTIVE, H), IP, p.EmcyCode.SETPOINT_UNDERRUN)),
    # e-stop
    (">", p.ESTOP),
    ("<", p.Emcy(1, p.EmcyCode.NETWORK_ESTOP, 0x11, sw(S.QUICK_STOP_ACTIVE, H), 258, 0x80)),
    ("<", p.Heartbeat(1, p.NmtState.PRE_OPERATIONAL)),
    ("<", p.Emcy(1, p.EmcyCode.HOST_HEARTBEAT_LOST, 0x11, sw(S.QUICK_STOP_ACTIVE, H), 258)),
    # SDO
    (">", p.SdoRequest(1, SdoRequestKind.DOWNLOAD, 0x6098, 0, bytes([19]))),
    ("<", p.SdoResponse(1, SdoResponseKind.DOWNLOAD_ACK, 0x6098, 0)),
    (">", p.SdoRequest(1, SdoRequestKind.UPLOAD, 0x6041, 0)),
    (
        "<",
        p.SdoResponse(
            1, SdoResponseKind.UPLOAD, 0x6041, 0, sw(S.QUICK_STOP_ACTIVE, H).to_bytes(2, "little")
        ),
    ),
    (">", p.SdoRequest(1, SdoRequestKind.DOWNLOAD, 0x1800, 1, (0x8000_0181).to_bytes(4, "little"))),
    # leaving e-stop / fault reset
    (">", p.NmtCommand(p.NmtCommandSpecifier.START, 0)),
    (">", p.ControlPdo(1, p.Command.DISABLE_VOLTAGE.value, IP)),
    (">", p.ControlPdo(1, p.Command.FAULT_RESET.value, IP)),
    ("<", p.Emcy(1, OK, 0x00, sw(S.SWITCH_ON_DISABLED, H), 259)),
    ("<", p.StatusPdo(3, sw(S.QUICK_STOP_ACTIVE, H | c.SW_TARGET_REACHED), IP,
                      p.EmcyCode.NETWORK_ESTOP)),
    (">", p.ControlPdo(3, p.Command.ENABLE_OPERATION.value, IP)),
    ("<", p.StatusPdo(3, sw(S.OPERATION_ENABLED, H | c.SW_TARGET_REACHED), IP, OK)),
    (">", p.ControlPdo(3, p.Command.QUICK_STOP.value, IP)),
    ("<", p.StatusPdo(3, sw(S.QUICK_STOP_ACTIVE, H | c.SW_TARGET_REACHED), IP, OK)),
    # pp jog, homing start, homing error
    (">", p.TargetPdo(1, 50000, 10000)),
    (">", p.ControlPdo(1, 0x000F | c.CW_NEW_SETPOINT, p.OpMode.PROFILE_POSITION)),
    (">", p.ControlPdo(1, 0x000F | c.CW_HOMING_START, p.OpMode.HOMING)),
    (
        "<",
        p.Emcy(
            1,
            p.EmcyCode.HOMING_FAILED,
            0xA1,
            sw(S.OPERATION_ENABLED, c.SW_HOMING_ERROR),  # sent while still moving: no bit 10
            0,
            p.emcy.HomingFailure.SWITCH_NOT_FOUND.value,
        ),
    ),
]

_LINE = re.compile(r"^([<>]) ([0-9A-F]{3})#([0-9A-F]*)\s*;")


def doc_frames() -> list[tuple[str, int, bytes]]:
    """Every frame line of the ```frames blocks of docs/protocol.md."""
    frames, inside = [], False
    for line in DOC.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            inside = line.strip() == "```frames"
            continue
        if inside and line.strip():
            match = _LINE.match(line)
            assert match, f"malformed example line: {line!r}"
            frames.append((match[1], int(match[2], 16), bytes.fromhex(match[3])))
    return frames


def test_document_has_exactly_the_mirrored_frames() -> None:
    assert len(doc_frames()) == len(EXPECTED)


@pytest.mark.parametrize("number", range(len(EXPECTED)))
def test_example_frame(number: int) -> None:
    direction, can_id, data = doc_frames()[number]
    want_direction, message = EXPECTED[number]
    assert direction == want_direction
    assert p.encode(message) == (can_id, data)
    assert p.decode(can_id, data) == message


def test_example_states_are_what_the_comments_say() -> None:
    by_frame = {(i, d): m for (_, i, d), (_, m) in zip(doc_frames(), EXPECTED, strict=True)}
    estop_emcy = by_frame[(0x081, bytes.fromhex("0090111782020180"))]
    assert p.state_from_statusword(estop_emcy.statusword) is S.QUICK_STOP_ACTIVE
    feedback = by_frame[(0x181, bytes.fromhex("3430000037920201"))]
    assert p.state_from_statusword(feedback.statusword) is S.OPERATION_ENABLED
    assert feedback.statusword & c.SW_HOMED and feedback.statusword & c.SW_IP_MODE_ACTIVE
    error = by_frame[(0x081, bytes.fromhex("20FFA13722000002"))]
    assert p.homing_status(error.statusword) is p.HomingStatus.ERROR_MOVING
