"""What holds each joint after a stop, read from its feedback (TPDO1) on frame time.

After a stop the host does not assume that a joint holds: it watches each drive's TPDO1
frames (position, statusword) once the drive has settled (out of OPERATION ENABLED and FAULT
REACTION ACTIVE; in QUICK STOP ACTIVE at standstill, bit 10; with the power stage off and a
brake fitted, the brake reported engaged, bit 14, or its engage time passed) for a window of
frame time, and calls it

- **held by torque**: positions still, power stage on (QUICK STOP ACTIVE / OPERATION ENABLED);
- **held by brake**: positions still, the holding brake engaged (statusword bit 14);
- **still (released)**: positions still, no torque and no brake (an unloaded axis);
- **NOT HELD**: the positions spread more than the still tolerance: moving, at the speed of
  a least-squares line through the window's positions;
- **NOT VERIFIED**: fewer than two frames in the window (a silent drive).

:func:`classify_hold` is the pure part (a window of samples in, a verdict out);
:class:`HoldWatch` finds one drive's window in its frames; :func:`observe_holds` runs the
watches of all drives until every window is complete.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from dockctl.protocol.cia402 import (
    SW_BRAKE_ENGAGED,
    SW_TARGET_REACHED,
    State,
    state_from_statusword,
)
from dockctl.protocol.errors import DecodeError

#: after the power stage turned off, how long past the brake's engage time the host waits
#: for the drive to report it engaged before it judges the joint anyway
BRAKE_REPORT_MARGIN_S = 0.2
#: host time beyond ``silent_s`` after which a bus that delivers nothing at all counts as silent
#: (frames handled late by a busy host move bus time, not this)
SILENT_BUS_S = 1.5


class Hold(enum.Enum):
    """What holds a joint after a stop, as its feedback showed."""

    TORQUE = "held by torque"
    BRAKE = "held by brake"
    RELEASED = "still (released)"
    NOT_HELD = "NOT HELD"
    NOT_VERIFIED = "NOT VERIFIED"


@dataclass(frozen=True)
class HoldSample:
    """One feedback frame: its timestamp (s, bus time), position (mm/deg) and statusword."""

    frame_s: float
    position: float
    statusword: int


@dataclass(frozen=True)
class HoldVerdict:
    """One joint after a stop.

    Attributes:
        joint: ``J1`` … ``J8``.
        hold: what held it (or that nothing did).
        unit: ``mm`` or ``deg``.
        speed_per_s: least-squares speed over the window, mm/s or deg/s (signed).
        moved: max − min of the window's positions, mm or deg.
        window_s: frame time the window spans.
        frames: feedback frames in the window.
        state: the CiA 402 state of the last frame (None: none, or not decodable).
        lift: the joint carries the segment's weight (a lift).
        by: what the samples were: ``TPDO1`` frames, or ``SDO`` uploads (its TPDO1 had a
            second producer, :mod:`.hold_sdo`).
    """

    joint: str
    hold: Hold
    unit: str
    speed_per_s: float
    moved: float
    window_s: float
    frames: int
    state: str | None
    lift: bool = False
    by: str = "TPDO1"

    @property
    def held(self) -> bool:
        return self.hold in (Hold.TORQUE, Hold.BRAKE)

    @property
    def still(self) -> bool:
        """Verified standing still (held or released)."""
        return self.hold in (Hold.TORQUE, Hold.BRAKE, Hold.RELEASED)

    def text(self) -> str:
        """``J3 held by brake``, ``J3 NOT HELD (moving -2.01 mm/s)``."""
        via = "" if self.by == "TPDO1" else \
            f" (read by {self.by}: its TPDO1 had a second producer)"
        if self.hold is Hold.NOT_HELD:
            return (f"{self.joint} NOT HELD (moving {self.speed_per_s:+.2f} {self.unit}/s)"
                    + via)
        if self.hold is Hold.NOT_VERIFIED:
            return f"{self.joint} NOT VERIFIED (no feedback)" + via
        return f"{self.joint} {self.hold.value}" + via

    def to_json(self) -> dict:
        return {"hold": self.hold.value, f"speed_{self.unit}_s": round(self.speed_per_s, 4),
                f"moved_{self.unit}": round(self.moved, 4), "window_s": round(self.window_s, 3),
                "frames": self.frames, "state": self.state, "lift": self.lift, "by": self.by}


def _state(statusword: int) -> State | None:
    try:
        return state_from_statusword(statusword)
    except DecodeError:
        return None


def classify_hold(joint: str, unit: str, samples: Sequence[HoldSample], still: float,
                  lift: bool = False) -> HoldVerdict:
    """Judge one joint on a window of its feedback.

    Args:
        joint, unit: the joint's name and unit (mm or deg).
        samples: the window's frames in frame-time order.
        still: the largest spread of positions (mm/deg) that is still standing still.
        lift: the joint carries the segment's weight.
    """
    if len(samples) < 2:
        last = _state(samples[-1].statusword) if samples else None
        return HoldVerdict(joint, Hold.NOT_VERIFIED, unit, 0.0, 0.0, 0.0, len(samples),
                           last.value if last else None, lift)
    t = np.array([s.frame_s for s in samples])
    p = np.array([s.position for s in samples])
    span_s = float(t[-1] - t[0])
    # the least-squares slope (scipy.stats.linregress's, without its import cost at every
    # verb's start-up); exactly 0 for positions that do not change
    dt = t - t.mean()
    speed = float(np.dot(dt, p - p.mean()) / np.dot(dt, dt)) if span_s > 0.0 else 0.0
    moved = float(np.ptp(p))
    word = samples[-1].statusword
    state = _state(word)
    if moved > still:
        hold = Hold.NOT_HELD
    elif word & SW_BRAKE_ENGAGED:
        hold = Hold.BRAKE
    elif state in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE):
        hold = Hold.TORQUE
    else:
        hold = Hold.RELEASED
    return HoldVerdict(joint, hold, unit, speed, moved, span_s, len(samples),
                       state.value if state else None, lift)


class HoldWatch:
    """One drive's window: frames fed in order; it starts when the drive has settled.

    Args:
        joint, unit, still, lift: as :func:`classify_hold`.
        window_s: the window's length in frame time.
        brake_engage_s: the drive's brake engage time (None: no brake fitted).
    """

    def __init__(self, joint: str, unit: str, still: float, window_s: float,
                 brake_engage_s: float | None, lift: bool = False) -> None:
        self.joint, self.unit, self.still, self.lift = joint, unit, still, lift
        self.window_s = window_s
        self.brake_engage_s = brake_engage_s
        self.start_s: float | None = None
        self._power_off_s: float | None = None
        self.samples: list[HoldSample] = []
        self.done = False

    def settled(self, s: HoldSample) -> bool:
        """Whether the drive has reached its end state in this frame."""
        state = _state(s.statusword)
        if state is None or state is State.FAULT_REACTION_ACTIVE:
            return False
        if state is State.QUICK_STOP_ACTIVE:
            return bool(s.statusword & SW_TARGET_REACHED)  # the ramp has ended
        if state is State.OPERATION_ENABLED or self.brake_engage_s is None:
            return state is not State.OPERATION_ENABLED
        if self._power_off_s is None:
            self._power_off_s = s.frame_s
        waited = s.frame_s - self._power_off_s
        return bool(s.statusword & SW_BRAKE_ENGAGED) or \
            waited > self.brake_engage_s + BRAKE_REPORT_MARGIN_S

    def feed(self, s: HoldSample) -> None:
        if self.done:
            return
        if self.start_s is None:
            if not self.settled(s):
                return
            self.start_s = s.frame_s
        if s.frame_s - self.start_s > self.window_s:
            self.done = True
            return
        self.samples.append(s)

    def begin_anyway(self, frame_s: float) -> None:
        """The drive never settled: judge it on what it does from ``frame_s`` on."""
        if self.start_s is None:
            self.start_s = frame_s

    def verdict(self) -> HoldVerdict:
        return classify_hold(self.joint, self.unit, self.samples, self.still, self.lift)


def observe_holds(drives, watches: Sequence[HoldWatch], after_s: float, clock,
                  settle_timeout_s: float, host_timeout_s: float, silent_s: float = 0.5,
                  poll_s: float = 0.02) -> list[HoldVerdict]:
    """Feed each drive's TPDO1 frames stamped after ``after_s`` to its watch until every
    window is complete; a drive that does not settle within ``settle_timeout_s`` of frame
    time is judged from then on, one that sends nothing for ``silent_s`` is NOT VERIFIED.

    Args:
        drives: the RemoteDrives, in the order of ``watches``.
        after_s: bus time (wall clock) from which frames count.
        clock: the link's bus clock (``newest_frame_s``: the newest frame handled).
        settle_timeout_s: frame time allowed for settling.
        host_timeout_s: host time after which the observation ends whatever came.
        silent_s: a drive with no frame this long after ``after_s`` (bus time; host time
            plus :data:`SILENT_BUS_S` when nothing is handled at all) is given up.
    """
    seen = [after_s] * len(watches)
    heard = [False] * len(watches)
    started = time.monotonic()
    deadline = started + host_timeout_s
    give_up_s = after_s + settle_timeout_s + max(w.window_s for w in watches) + 0.5
    while True:
        for i, (d, w) in enumerate(zip(drives, watches, strict=True)):
            for fb in d.feedback_after(seen[i]):
                if w.start_s is None and fb.frame_s > after_s + settle_timeout_s:
                    w.begin_anyway(fb.frame_s)
                w.feed(HoldSample(fb.frame_s, fb.position, fb.statusword))
                seen[i] = fb.frame_s
                heard[i] = True
        # bus time says a drive is silent; host time only when nothing at all is handled
        silent = clock.newest_frame_s > after_s + silent_s or \
            time.monotonic() > started + silent_s + SILENT_BUS_S
        if all(w.done or (silent and not h) for w, h in zip(watches, heard, strict=True)):
            break
        if time.monotonic() > deadline or clock.newest_frame_s > give_up_s:
            break
        time.sleep(poll_s)
    return [w.verdict() for w in watches]


def hold_summary(verdicts: Sequence[HoldVerdict]) -> str:
    """Every joint's verdict in joint order: ``J1 still (released), …, J3 held by brake``."""
    return ", ".join(v.text() for v in verdicts)


def lift_alarm(verdicts: Sequence[HoldVerdict]) -> str | None:
    """The loud line for lifts that are not verified held (upper case), or None."""
    bad = [v for v in verdicts if v.lift and not v.held]
    if not bad:
        return None
    return "; ".join(f"LIFT {v.text().upper()}" for v in bad)
