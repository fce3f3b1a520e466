"""Applying a row's fault (docs/reliability.md) and taking it away again."""

from __future__ import annotations

import signal
import time

from fault_rig import (
    ENCODER_GLITCH,
    HEARTBEAT_PAUSED,
    LIMIT_SWITCH,
    MUTE,
    RPDO_DELAYED,
    RPDO_DROPPED,
    STALL,
    Injection,
    clear_all,
    inject,
    start_flood,
    start_hostile,
)
from mp_rig import Proc

FLOOD_HZ, FLOOD_S = 3000.0, 5.0
DLC_HZ = 200.0

INJECTED = {"stall": STALL, "encoder glitch": ENCODER_GLITCH, "limit switch": LIMIT_SWITCH,
            "heartbeat paused": HEARTBEAT_PAUSED, "RPDO dropped": RPDO_DROPPED,
            "RPDO delayed 200 ms": RPDO_DELAYED, "drive muted": MUTE,
            "paired mismatch 1.5 mm": Injection(5, 1500, 4),
            "paired mismatch 3 mm": Injection(5, 3000, 4)}
#: fault -> hostile.py mode (a second transmitter, from a process of its own)
HOSTILE = {"forged TPDO1 ahead": "tpdo1-ahead", "forged SYNC": "sync",
           "forged host heartbeat": "host-heartbeat", "NMT from another master": "nmt",
           "drive boot-up": "boot-up", "NMT reset of the lift": "nmt-reset"}
#: faults after which the drive set is powered again (a new virtual-axes process)
POWER_CYCLE = ("drive muted", "drives killed")


class Applied:
    """A fault applied; ``end()`` waits for what runs beside the command (floods, frames)."""

    def __init__(self) -> None:
        self.side = None  # a flood or hostile process
        self.second: Proc | None = None
        self.killed_host = False
        self.t_kill_s = 0.0  # time.monotonic() of the SIGKILL

    def end(self) -> None:
        if self.side is not None:
            self.side.wait(FLOOD_S + 30)


def apply(row, axes, b: Proc | None, second_dock) -> Applied:
    """Applies ``row``'s fault; ``b`` is the command it hits (None at idle);
    ``second_dock()`` starts another dock (the one-master check)."""
    a = Applied()
    fault, node = row.fault, row.joint
    if fault in INJECTED:
        assert inject(axes.port, node, INJECTED[fault]), f"J{node} did not acknowledge {fault}"
    elif fault in HOSTILE:
        a.side = start_hostile(axes.port, HOSTILE[fault], node, axes.out_dir)
    elif fault == "drives killed":
        axes.proc.signal(signal.SIGKILL)
    elif fault.startswith("host stopped"):
        b.signal(signal.SIGSTOP)
        time.sleep(float(fault.split()[2]))
        b.signal(signal.SIGCONT)
    elif fault == "host killed":
        a.t_kill_s = b.signal(signal.SIGKILL)
        a.killed_host = True
    elif fault == "second dock":
        a.second = second_dock()
    elif fault.startswith("flood"):
        a.side = start_flood(axes.port, "random", FLOOD_HZ, FLOOD_S, axes.out_dir)
    elif fault == "wrong-DLC frames":
        a.side = start_flood(axes.port, "wrong-dlc", DLC_HZ, FLOOD_S, axes.out_dir)
    else:
        raise AssertionError(fault)
    return a


def repair(row, axes) -> None:
    """The fault taken away: a 0x2020 fault switched off on its drive; a muted or killed drive
    set powered again (a new virtual-axes process, un-homed, on the same bus)."""
    if row.fault in POWER_CYCLE:
        axes.close()
        axes.proc = None
        axes.ensure(keep_port=True)
        return
    if axes.proc.poll() is None and row.joint:
        clear_all(axes.port, [row.joint])
