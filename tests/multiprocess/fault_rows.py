"""The rows of the fault matrix (docs/reliability.md) and what each must come to.

A row is one fault in one phase on one drive. What it must come to is written once per fault
and phase in ``EXPECT``: the exit code of the command the fault hit and a regular expression
the reason it gives must match (searched in the host's first e-stop reason, or the command's
last line; ``{j}`` stands for the faulted joint's number). Every row also requires that each
lift (J3, J7) moved less than ``LIFT_HELD_MM`` in the ~2 s after the command ended.

``FULL_CHECK`` names the rows after which ``status``, ``reset`` and ``home + dock`` are run and
must all succeed; after the others the rig only takes the fault away and the next row starts
with ``reset`` (and homes if the row left the drives un-homed or their feedback shifted).
"""

from __future__ import annotations

from dataclasses import dataclass

LIFTS = (3, 7)
#: how far a lift may move after a stop with the shipped configuration (mm)
LIFT_HELD_MM = 0.5

DRIVE_FAULTS = ("stall", "encoder glitch", "limit switch", "heartbeat paused", "RPDO dropped",
                "RPDO delayed 200 ms", "drive muted")
PHASES = ("homing", "streaming", "idle", "reset")

#: (fault, phase) -> (exit code, reason regex); {j} is the faulted joint's number
EXPECT: dict[tuple[str, str], tuple[int, str]] = {
    ("stall", "homing"): (3, r"J{j}: motor blocked"),
    ("stall", "streaming"): (3, r"J{j}: motor blocked"),
    ("stall", "idle"): (3, r"J{j}: motor blocked"),
    ("stall", "reset"): (0, r"J{j}\b"),
    ("encoder glitch", "homing"): (3, r"J{j}: encoder glitch"),
    ("encoder glitch", "streaming"): (3, r"J{j}: encoder glitch"),
    ("encoder glitch", "idle"): (3, r"rigid.body|re-home"),
    ("encoder glitch", "reset"): (0, r"J{j}\b"),
    ("limit switch", "homing"): (3, r"J{j}: homing failed|J{j}: positive limit switch"),
    ("limit switch", "streaming"): (3, r"J{j}: positive limit switch"),
    ("limit switch", "idle"): (3, r"J{j}: limit switch"),
    # a reset stands still: it succeeds and names the switch (a latched machine could not be
    # moved off it)
    ("limit switch", "reset"): (0, r"J{j}: .*positive limit switch active"),
    ("heartbeat paused", "homing"): (3, r"J{j}: heartbeat lost"),
    ("heartbeat paused", "streaming"): (3, r"J{j}: heartbeat lost"),
    ("heartbeat paused", "idle"): (4, r"no heartbeat from J{j}\b"),
    ("heartbeat paused", "reset"): (4, r"J{j}\b"),
    ("RPDO dropped", "homing"): (0, ""),
    ("RPDO dropped", "streaming"): (3, r"J{j}: setpoint underrun"),
    ("RPDO dropped", "idle"): (3, r"J{j} holds 0 of the"),
    ("RPDO dropped", "reset"): (0, r"J{j}\b"),
    ("RPDO delayed 200 ms", "homing"): (0, ""),
    ("RPDO delayed 200 ms", "streaming"): (0, ""),
    ("RPDO delayed 200 ms", "idle"): (0, ""),
    ("RPDO delayed 200 ms", "reset"): (0, r"J{j}\b"),
    ("drive muted", "homing"): (3, r"J{j}: heartbeat lost"),
    ("drive muted", "streaming"): (3, r"J{j}: "),
    ("drive muted", "idle"): (4, r"no heartbeat from J{j}\b"),
    ("drive muted", "reset"): (4, r"J{j}\b"),
    # ---- processes (not per drive) ------------------------------------------------------
    ("drives killed", "homing"): (3, ""),
    ("drives killed", "streaming"): (3, ""),
    ("drives killed", "idle"): (4, r"no heartbeat from J1\b"),
    ("host stopped 0.5 s", "homing"): (3, ""),
    ("host stopped 0.5 s", "streaming"): (3, ""),
    ("host stopped 2 s", "homing"): (3, ""),
    ("host stopped 2 s", "streaming"): (3, ""),
    ("host killed", "homing"): (-9, ""),
    ("host killed", "streaming"): (-9, ""),
    ("second dock", "homing"): (0, ""),
    ("second dock", "streaming"): (0, ""),
    # ---- other programs on the bus --------------------------------------------------------
    ("flood 3000 frames/s", "homing"): (0, ""),
    ("flood 3000 frames/s", "streaming"): (0, ""),
    ("flood 3000 frames/s", "idle"): (0, ""),
    ("wrong-DLC frames", "homing"): (0, ""),
    ("wrong-DLC frames", "streaming"): (0, ""),
    ("wrong-DLC frames", "idle"): (0, ""),
    # ---- a lift rebooted; paired joints that disagree; a second transmitter ----------------
    # an NMT reset from another process is a second master: the e-stop names its frame
    ("NMT reset of the lift", "streaming"): (3, r"J{j}\b.*(boot|reset|heartbeat|NMT)|"
                                                r"NMT command 000#810{j}\b.*not sent by this host"),
    ("paired mismatch 1.5 mm", "idle"): (3, r"rigid.body.*re-home|re-home"),
    ("paired mismatch 3 mm", "idle"): (3, r"rigid.body.*re-home|re-home"),
    ("forged TPDO1 ahead", "streaming"): (3, r"(0x18{j}|TPDO1).*(J{j}|node {j})|J{j}.*TPDO1"),
    ("forged SYNC", "streaming"): (3, r"SYNC"),
    ("forged host heartbeat", "streaming"): (3, r"0x77F|host heartbeat"),
    ("NMT from another master", "streaming"): (3, r"NMT"),
    ("drive boot-up", "streaming"): (3, r"J{j}\b.*boot"),
}


#: (fault, phase, joint) whose outcome differs from its fault and phase's: an encoder glitch
#: on an idle lift moves one support point vertically, which is a pitch of the segment, not a
#: strain: no check of the measured joints can tell it from a real pitch (docs/reliability.md),
#: so the dock runs from the glitched pose; what must hold is that no lift moves after it.
EXPECT_JOINT: dict[tuple[str, str, int], tuple[int, str]] = {
    ("encoder glitch", "idle", 3): (0, ""),
    ("encoder glitch", "idle", 7): (0, ""),
}
#: (fault, phase) refused before anything moves: no stream starts and so no e-stop is sent
REFUSED_BEFORE_MOTION = {("encoder glitch", "idle"), ("paired mismatch 1.5 mm", "idle"),
                         ("paired mismatch 3 mm", "idle")}
#: rows whose expectation is not met yet (marked ``faults_open``, not run by ``.ci/run``;
#: docs/reliability.md says what each shows)
OPEN: set[str] = set()


@dataclass(frozen=True)
class Row:
    """One fault in one phase on one drive (``joint`` 0: not a drive's fault)."""

    fault: str
    phase: str  # homing | streaming | idle | reset
    joint: int
    full_check: bool

    @property
    def expected(self) -> tuple[int, str]:
        return EXPECT_JOINT.get((self.fault, self.phase, self.joint),
                                EXPECT[(self.fault, self.phase)])

    @property
    def rc(self) -> int:
        return self.expected[0]

    @property
    def reason(self) -> str:
        return self.expected[1].replace("{j}", str(self.joint))

    @property
    def refused(self) -> bool:
        """Refused before anything moves (no stream, no e-stop)."""
        return (self.fault, self.phase) in REFUSED_BEFORE_MOTION and self.rc == 3

    @property
    def extended(self) -> bool:
        """Run with the whole matrix, not in the set ``.ci/run`` runs (which keeps under its
        time budget: the lifts in every phase, J1 while streaming, the setpoint-stream faults
        on J1, and every row that is not a drive's fault): a drive fault on the roll table J4,
        or on J1 outside a stream."""
        if self.fault not in DRIVE_FAULTS:
            return False
        return self.joint == 4 or (self.joint == 1 and self.phase != "streaming"
                                   and self.fault not in STREAM_FAULTS)

    @property
    def name(self) -> str:
        where = f"-J{self.joint}" if self.joint else ""
        return f"{self.fault}-{self.phase}{where}".replace(" ", "_").replace("/", "")


#: the representative subset with the whole check afterwards (``status``, ``reset``,
#: ``home + dock``): a drive fault of each kind of stop (the drive's EMCY, a feedback check,
#: a limit, a power cycle), on J1 and on both lifts, and one row of each other kind
FULL_CHECK = {
    ("stall", "streaming", 1), ("stall", "reset", 7),
    ("limit switch", "streaming", 3), ("drive muted", "idle", 1),
    ("drives killed", "streaming", 0), ("host killed", "streaming", 0),
    ("host stopped 2 s", "streaming", 0), ("NMT reset of the lift", "streaming", 3),
    ("paired mismatch 3 mm", "idle", 1), ("forged TPDO1 ahead", "streaming", 1),
}
#: faults of the setpoint stream (RPDO2): a homing and a reset send none, so those rows are
#: run on J1 only
STREAM_FAULTS = ("RPDO dropped", "RPDO delayed 200 ms")


def _drive_rows() -> list[Row]:
    rows = []
    for fault in DRIVE_FAULTS:
        for phase in PHASES:
            if (fault, phase) not in EXPECT:
                continue
            # lifts first: both in every phase, then J1 and the roll table J4
            joints = [1] if fault in STREAM_FAULTS and phase in ("homing", "reset") else [
                *LIFTS, 1, 4]
            rows += [Row(fault, phase, j, (fault, phase, j) in FULL_CHECK) for j in joints]
    return rows


def _rows() -> list[Row]:
    rows = _drive_rows()
    for fault, phase in EXPECT:
        if fault in DRIVE_FAULTS:
            continue
        if fault == "NMT reset of the lift":
            joints = list(LIFTS)
        elif fault.startswith("paired mismatch") or fault.startswith("forged TPDO1"):
            joints = [1]
        elif fault == "drive boot-up":
            joints = [3]
        else:
            joints = [0]
        rows += [Row(fault, phase, j, (fault, phase, j) in FULL_CHECK) for j in joints]
    return rows


ROWS = _rows()
