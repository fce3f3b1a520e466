"""docs/protocol.md §4 (0x60C2 checked write by write) and §11 (the e-stop latch 0x2060)
against the virtual drive on its manual clock, raw frames; and the host's connect-time 0x60C2
writes at every supported period against drives that check each write."""

from __future__ import annotations

from pathlib import Path

import pytest
from spec_wire import Wire, enable

from dockctl import protocol as p
from dockctl.protocol import objects as od
from dockctl.protocol.sdo import SdoRequest, SdoRequestKind, SdoResponseKind
from dockctl.protocol.timing import SUPPORTED_PERIODS_US, InterpolationPeriod, period_writes

PP = p.OpMode.PROFILE_POSITION
PERIOD = od.INTERPOLATION_TIME_PERIOD
ROOT = Path(__file__).resolve().parents[2]


def _refused(wire: Wire, index: int, sub: int, data: bytes) -> bool:
    answer = wire.sdo(SdoRequest(1, SdoRequestKind.DOWNLOAD, index, sub, data))
    return answer.kind is SdoResponseKind.ABORT


def _period_us(wire: Wire) -> int:
    return InterpolationPeriod(wire.read(PERIOD, 1), wire.read(PERIOD, 2, signed=True)).period_us


def test_0x60c2_default_is_10_ms_as_10_times_10e_minus_3(wire: Wire) -> None:
    assert (wire.read(PERIOD, 1), wire.read(PERIOD, 2, signed=True)) == (10, -3)


def test_0x60c2_write_giving_an_unsupported_period_is_refused_and_changes_nothing(wire) -> None:
    assert _refused(wire, PERIOD, 1, bytes([40]))  # 40 ms
    assert _refused(wire, PERIOD, 2, (-2).to_bytes(1, "little", signed=True))  # 100 ms
    assert _refused(wire, PERIOD, 1, bytes([1]))  # 1 ms
    assert _period_us(wire) == 10_000


@pytest.mark.parametrize("period_us", SUPPORTED_PERIODS_US)
def test_every_supported_period_is_reached_from_the_default_by_checked_writes(wire, period_us):
    writes = period_writes(10, -3, period_us)
    assert len(writes) <= 1
    for sub, value in writes:
        wire.write(PERIOD, sub, value, 1)
    assert _period_us(wire) == period_us
    for sub, value in period_writes(wire.read(PERIOD, 1), wire.read(PERIOD, 2, signed=True),
                                    10_000):
        wire.write(PERIOD, sub, value, 1)  # and back
    assert _period_us(wire) == 10_000


def test_from_1_times_10e_minus_2_only_10_ms_is_reachable() -> None:
    assert period_writes(1, -2, 10_000) == []
    for period_us in (2000, 4000):
        with pytest.raises(p.EncodeError):
            period_writes(1, -2, period_us)  # every single write: 1, 20, 100 ms ...


def test_estop_latch_holds_cause_detail_age_and_prior_error_until_cleared(wire: Wire) -> None:
    assert wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_CAUSE) == 0
    wire.send(p.ESTOP)  # every drive, whatever its state (J1 here: SWITCH ON DISABLED)
    wire.step(250)
    assert wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_CAUSE) == 0x9000
    assert wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_DETAIL) == 0x80
    assert 240 <= wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_AGE_MS) <= 260
    assert wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_PRIOR_ERROR) == 0
    # a later event does not overwrite it; state transitions do not clear it
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.START, 0))
    enable(wire, PP)
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.STOP, 0))
    wire.step(5)
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.ENTER_PRE_OPERATIONAL, 0))
    wire.step(5)
    assert wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_DETAIL) == 0x80
    assert wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_AGE_MS) >= 250
    assert _refused(wire, od.ESTOP_LATCH, od.ESTOP_LATCH_CAUSE, (0x9000).to_bytes(2, "little"))
    wire.write(od.ESTOP_LATCH, od.ESTOP_LATCH_CAUSE, 0, 2)
    assert wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_CAUSE) == 0
    assert wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_AGE_MS) == 0


def test_host_configures_each_supported_period_on_drives_that_check_each_write(tmp_path):
    """The host's connect writes 0x60C2 at 2, 4 and 10 ms and the drives, which check every
    write, accept each one (read back by SDO)."""
    from dockctl.host.executor.config import load_machine_config
    from dockctl.host.executor.session import Session
    from dockctl.host.planning import load_mechanism
    from dockctl.host.transport.bus import BusConfig

    text = (ROOT / "configs" / "machine.yaml").read_text()
    assert "period_s: 0.01\n" in text
    mech = load_mechanism()
    for period_us in SUPPORTED_PERIODS_US:
        path = tmp_path / f"machine-{period_us}.yaml"
        path.write_text(text.replace("period_s: 0.01\n", f"period_s: {period_us / 1e6:g}\n", 1))
        with Session(BusConfig(None), load_machine_config(str(path)), mech) as s:
            s.connect()
            for node in s.axes.nodes:
                rec = node.sdo[PERIOD]
                found = InterpolationPeriod(int(rec[1].raw), int(rec[2].raw)).period_us
                assert found == period_us, (node.id, found)


def test_a_lost_host_heartbeat_latches_only_a_drive_that_had_something_to_stop(wire) -> None:
    host_heartbeat = p.Heartbeat(p.HOST_NODE_ID, p.NmtState.OPERATIONAL)
    wire.send(host_heartbeat)  # the drives start watching (0x1016:01 = 250 ms at power-up)
    wire.step(300)  # ... and lose it: J1 stands in SWITCH ON DISABLED
    assert wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_CAUSE) == 0
    enable(wire, PP)
    wire.send(host_heartbeat)
    wire.step(300)  # lost again, J1 energised: it stops, and keeps why
    assert wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_CAUSE) == 0x8130
    assert wire.read(od.ESTOP_LATCH, od.ESTOP_LATCH_DETAIL) == 0
