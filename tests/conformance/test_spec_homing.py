"""docs/protocol.md §8 homing from any state: the acknowledgement of a homing start (bits 13,
12, 10 = 0 and 0x6061 = 6 in the frame right after bit 4 rises) comes before any result, so a
host that waits for it never reads a stale result of an earlier homing."""

from __future__ import annotations

from spec_wire import NODE, Wire, control, emcys, enable, hold_after_stop

from dockctl import protocol as p
from dockctl.protocol import cia402
from dockctl.protocol import objects as od

HM = p.OpMode.HOMING
MASK = cia402.SW_HOMING_ERROR | cia402.SW_HOMING_ATTAINED | cia402.SW_TARGET_REACHED


def start_homing(wire: Wire) -> list[p.StatusPdo]:
    """Bit 4 rising; the TPDO2 frames the drive answers within the same tick."""
    wire.send(p.ControlPdo(NODE, 0x001F, HM))
    return [m for m in wire.step(1) if isinstance(m, p.StatusPdo) and m.node_id == NODE]


def assert_acknowledged(frames: list[p.StatusPdo]) -> None:
    assert frames, "a TPDO2 answers the homing start"
    first = frames[0]
    assert first.op_mode_display is HM
    assert first.statusword & MASK == 0  # homing in progress
    assert not first.statusword & cia402.SW_HOMED


def home_here(wire: Wire) -> None:
    wire.write(od.HOMING_METHOD, 0, 37, 1)
    assert_acknowledged(start_homing(wire))
    wire.step(5)
    status = wire.last_statusword()
    assert p.homing_status(status) is p.HomingStatus.COMPLETED and status & cia402.SW_HOMED


def test_rehoming_a_homed_drive_is_acknowledged_before_its_result(wire: Wire) -> None:
    enable(wire, HM)
    home_here(wire)
    control(wire, 0x000F, HM)  # bit 4 low: the next rising edge starts a new homing
    assert p.homing_status(wire.last_statusword()) is p.HomingStatus.COMPLETED  # the old one
    home_here(wire)


def test_rehoming_on_the_home_switch_reports_no_stale_attained(wire: Wire) -> None:
    enable(wire, HM)
    home_here(wire)
    control(wire, 0x000F, HM)
    wire.write(od.HOMING_METHOD, 0, 19, 1)
    wire.write(od.HOMING_SPEEDS, 1, 20_000, 4)
    wire.write(od.HOMING_SPEEDS, 2, 2_000, 4)
    wire.write(od.HOMING_ACCELERATION, 0, 200_000, 4)
    mark = wire.ticks
    assert_acknowledged(start_homing(wire))
    for _ in range(100):
        wire.step(100)
        if p.homing_status(wire.last_statusword()) is p.HomingStatus.COMPLETED:
            break
    words = [m.statusword for m in wire.of(p.StatusPdo, since=mark)]
    first_attained = next(i for i, w in enumerate(words) if w & cia402.SW_HOMING_ATTAINED)
    assert first_attained > 0 and all(w & MASK == 0 for w in words[:first_attained])
    assert p.homing_status(words[-1]) is p.HomingStatus.COMPLETED
    assert abs(wire.drives.true_position("J1")) < 0.1  # the home switch edge is at 0 mm


def test_homing_after_an_estop_and_reset(wire: Wire) -> None:
    hold_after_stop(wire)
    enable(wire, HM)
    home_here(wire)
    wire.send(p.ESTOP)
    wire.step(100)
    assert p.state_from_statusword(wire.read(od.STATUSWORD)) is p.State.QUICK_STOP_ACTIVE
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.START, 0))  # dockctl reset
    wire.step()
    control(wire, 0x0000, HM)  # transition 12, EMCY 0x0000
    assert wire.read(od.ERROR_CODE) == 0
    for word in (0x06, 0x07, 0x0F):
        control(wire, word, HM)
    assert p.homing_status(wire.last_statusword()) is p.HomingStatus.COMPLETED  # still homed
    home_here(wire)


def test_an_unsupported_method_errs_only_after_the_acknowledgement(wire: Wire) -> None:
    enable(wire, HM)
    wire.write(od.HOMING_METHOD, 0, 1, 1)  # needs an index pulse
    assert_acknowledged(start_homing(wire))
    wire.step(3)
    assert p.homing_status(wire.last_statusword()) is p.HomingStatus.ERROR_STANDSTILL
    control(wire, 0x000F, HM)
    wire.write(od.HOMING_METHOD, 0, 37, 1)
    home_here(wire)  # the error is cleared (EMCY 0x0000) by the next start
    assert emcys(wire, p.EmcyCode.NO_ERROR)


def test_a_halt_interrupts_homing_without_emcy(wire: Wire) -> None:
    enable(wire, HM)
    wire.write(od.HOMING_METHOD, 0, 19, 1)
    assert_acknowledged(start_homing(wire))
    wire.step(50)
    control(wire, 0x011F, HM)  # halt (bit 8)
    wire.step(500)
    assert p.homing_status(wire.last_statusword()) is p.HomingStatus.INTERRUPTED_OR_NOT_STARTED
    assert not emcys(wire, p.EmcyCode.HOMING_FAILED)


def test_the_homing_timeout_object(wire: Wire) -> None:
    enable(wire, HM)
    wire.write(od.HOMING_METHOD, 0, 19, 1)
    wire.write(od.HOMING_SPEEDS, 1, 100, 4)  # 0.1 mm/s: far too slow
    wire.write(od.HOMING_TIMEOUT, 0, 200, 4)  # ms
    start_homing(wire)
    wire.step(150)
    assert not emcys(wire, p.EmcyCode.HOMING_FAILED)
    wire.step(100)
    failed = emcys(wire, p.EmcyCode.HOMING_FAILED)
    assert failed and failed[0].detail == p.emcy.HomingFailure.TIMEOUT.value
