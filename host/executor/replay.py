"""``replay --execute``: a recording's setpoints streamed to the drives again, verified first.

:func:`load_replay` reads what is to be streamed from a recording and checks it before any bus
is opened (exit 2): a dockctl recording (its ``dockctl`` metadata and setpoint channel), not
truncated (a file that ended without its footer is refused, whatever it holds), each recorded
stream (approach, dock, jog) at the replay's rate passes the same limit check as a plan —
stroke, velocity, acceleration and jerk (:func:`dockctl.host.planning.sampled.verify_samples`)
— from rest and to rest (a stream cut off mid-motion ends in a step). :func:`execute_replay`
then streams them in order, each only if the machine is homed and stands within the plan-start
tolerance of its first setpoint (moving there first by a short jerk-limited line if it is not
within quantisation of it); the stream's own start check (no step, ever) applies as to every
stream.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from dockctl.host.devices.state import MachineState
from dockctl.host.errors import InputError, MotionAborted
from dockctl.host.executor.motion import measured_pose, run_stream
from dockctl.host.executor.profiles import pose_line_profile, resample_profile
from dockctl.host.executor.session import Session
from dockctl.host.executor.start_check import START_STEP, per_joint, worst_joint
from dockctl.host.planning import Pose, forward
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.planning.sampled import verify_samples
from dockctl.host.recording import EventKind, Recording
from dockctl.host.recording.analysis import window_mask
from dockctl.protocol.joints import JOINT_NAMES, JOINTS

#: An executed replay at less than 1 % of the recorded speed is a typo, not a test.
MIN_REPLAY_RATE = 0.01
MAX_REPLAY_SLOTS = 2_000_000


@dataclass(frozen=True)
class ReplayPlan:
    """What a replay streams: each recorded stream at the stream period, verified.

    Attributes:
        source: the recording's path.
        rate: time scale (≤ 1: slower than recorded).
        segments: (N_i, 8) setpoints per recorded stream, at the stream period.
    """

    source: str
    rate: float
    segments: tuple[np.ndarray, ...]


@dataclass(frozen=True)
class ReplaySummary:
    segments: int
    duration_s: float
    rate: float


def _segments(t_s: np.ndarray, positions: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Split recorded setpoints into streams (motion time restarts at 0 with each stream)."""
    cuts = [0] + [i for i in range(1, len(t_s)) if t_s[i] <= t_s[i - 1]] + [len(t_s)]
    out = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b - a >= 2:
            out.append((t_s[a:b] - t_s[a], positions[a:b]))
    return out


def _check_source(rec: Recording) -> None:
    """A dockctl recording, complete."""
    meta = rec.metadata.get("dockctl")
    if not meta or "verb" not in meta:
        raise InputError(f"{rec.path}: not a dockctl recording (no dockctl metadata): "
                         "refusing to stream its setpoints")
    if rec.salvaged:
        why = rec.salvage_reason or "no footer"
        raise InputError(f"{rec.path}: the recording is truncated ({why}): refusing to stream "
                         "a recording that may end mid-motion")


#: Weights giving a stream's rest start from its slots 1..3: the position ``c`` of
#: ``q(t) = c + j t³/6 + s t⁴/24`` (at rest at t = 0: no velocity, no acceleration) through
#: slots 1, 2 and 3 (times 1, 2, 3 periods).
_REST_START = np.linalg.solve(np.array([[1.0, k**3 / 6.0, k**4 / 24.0] for k in (1, 2, 3)]).T,
                              np.array([1.0, 0.0, 0.0]))


def _without_start_step(p: np.ndarray, dt_s: float, mech: Mechanism, what: str) -> np.ndarray:
    """The recorded stream with slot 0 replaced by where its motion starts from rest.

    A stream's slot 0 is where the drives stood (older recordings: the measured position of
    that run, within quantisation of its plan), and a replay's own slot 0 is where the drives
    stand then (the stream's start check takes it). Slot 0 is checked for a step against the
    rest start its slots 1..3 imply (``_REST_START``: exact to the plan's fifth derivative,
    nanometres), and that rest start is what the limits are checked from: replacing slot 0 by
    slot 1 instead would put a jerk of (slot 2 − slot 1)/T³ at the start of a plan at its
    jerk limit.

    Raises:
        InputError: slot 0 is farther from the rest start than quantisation plus one slot at
            the velocity limit (a step).
    """
    out = np.array(p, dtype=float)
    if len(out) < 4:
        return out
    start = _REST_START @ out[1:4]
    allowed = START_STEP + mech.limits_array()[1] * dt_s
    lead = np.abs(start - out[0])
    j = worst_joint(lead, allowed)
    if j is not None:
        raise InputError(f"{what} starts with a step: {JOINT_NAMES[j]} {lead[j]:.3f} "
                         f"{JOINTS[j].unit} from slot 0 to where slot 1 moves from (at most "
                         f"{allowed[j]:.3f})")
    out[0] = start
    return out


def _at_end(check, setpoints: np.ndarray, period_s: float) -> str:
    """Why a stream whose worst violation is in its last slots fails: it does not end at rest."""
    end_s = (len(setpoints) - 1) * period_s
    worst = max(check.violations(), key=lambda c: c.ratio)
    if worst.kind != "position" and worst.time_s > end_s - 3 * period_s:
        return " (it does not end at rest: cut off mid-motion?)"
    return ""


def load_replay(rec: Recording, mech: Mechanism, period_s: float, rate: float,
                start_s: float | None = None, end_s: float | None = None) -> ReplayPlan:
    """The recorded streams, resampled at ``period_s`` and ``rate``, every one verified.

    Raises:
        InputError: a foreign or truncated recording, no setpoints in the window, a rate out
            of range, or a stream that breaks a stroke or a velocity, acceleration or jerk
            limit, or does not start and end at rest (named: stream, joint, value, limit).
    """
    if not (math.isfinite(rate) and MIN_REPLAY_RATE <= rate <= 1.0):
        raise InputError(f"--rate {rate:g}: an executed replay runs at {MIN_REPLAY_RATE:g}..1 "
                         "of the recorded speed")
    _check_source(rec)
    sp = rec.setpoints
    if sp.positions.shape[0] < 2:
        raise InputError(f"{rec.path}: no setpoints to execute")
    mask = window_mask(sp.log_time_ns, rec, start_s, end_s)
    found = _segments(np.asarray(sp.motion_time_s)[mask], np.asarray(sp.positions)[mask])
    if not found:
        raise InputError(f"{rec.path}: fewer than two setpoints in the window")
    if not np.isfinite(np.concatenate([p for _, p in found])).all():
        raise InputError(f"{rec.path}: a recorded setpoint is not a finite number")
    slots = sum(t[-1] for t, _ in found) / rate / period_s
    if slots > MAX_REPLAY_SLOTS:
        raise InputError(f"--rate {rate:g}: the replay would stream {slots:.3g} slots, more than "
                         f"{MAX_REPLAY_SLOTS:.0f} ({MAX_REPLAY_SLOTS * period_s / 3600:g} h)")
    segments = []
    for i, (t, p) in enumerate(found):
        p = _without_start_step(p, float(t[1] - t[0]), mech, f"{rec.path}: recorded stream "
                                f"{i + 1} of {len(found)}")
        setpoints = resample_profile(t / rate, p, period_s)
        check = verify_samples(mech, setpoints, period_s)
        if not check.ok:
            raise InputError(f"{rec.path}: recorded stream {i + 1} of {len(found)} at rate "
                             f"{rate:g} refused{_at_end(check, setpoints, period_s)}: "
                             + "; ".join(str(c) for c in check.violations()))
        segments.append(setpoints)
    return ReplayPlan(str(rec.path), rate, tuple(segments))


def execute_replay(session: Session, plan: ReplayPlan,
                   say: Callable[[str], None] = lambda text: None) -> ReplaySummary:
    """Stream each verified stream, each from where the machine stands.

    Raises:
        MotionAborted: not homed, or E-STOP during the replay, or a stream refused at its start.
        InputError: the machine does not stand at a stream's first setpoint.
    """
    cfg = session.cfg
    if session.machine.state is not MachineState.HOMED:
        raise MotionAborted("replay refused: machine is not homed (use --home)")
    tol = per_joint(cfg.tolerances.plan_start_mm, cfg.tolerances.plan_start_deg)
    total = 0.0
    for i, setpoints in enumerate(plan.segments):
        current = np.asarray(session.axes.positions())
        d = np.abs(current - setpoints[0])
        j = worst_joint(d, tol)
        if j is not None:
            raise InputError(f"segment {i + 1} starts with {JOINT_NAMES[j]} at "
                             f"{setpoints[0][j]:.3f}, machine stands at {current[j]:.3f} "
                             f"(tolerance {tol[j]})")
        if (d > START_STEP).any():  # near, not at, the start: a short jerk-limited move there first
            start, _ = measured_pose(session)
            there = Pose.from_sequence(np.asarray(forward(session.mech, setpoints[0]).poses,
                                                  dtype=float))
            session.recorder.event(EventKind.MOTION, f"approach to the start of replay {i + 1}")
            run_stream(session, pose_line_profile(session, start, there), there, "approach")
        session.recorder.event(EventKind.MOTION, f"segment replay {i + 1}")
        say(f"replaying recorded stream {i + 1} of {len(plan.segments)}")
        result = run_stream(session, setpoints, None, "replay")
        total += result.duration_s
    return ReplaySummary(len(plan.segments), total, plan.rate)
