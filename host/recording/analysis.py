"""Numbers from recordings: tracking error of one run, differences between two runs.

Time bases (see ``docs/recording.md``): tracking error compares setpoint and feedback on the host
monotonic clock — a setpoint's ``host_time_s`` is when it is due at the drives, a feedback's when
it was received. Setpoints are interpolated linearly at each feedback time; only feedback inside
the span of the setpoints counts. Two runs are compared on "time since motion start"
(the host time of motion_time_s = 0, or the first feedback if there are no setpoints).
Windows (``start_s``/``end_s``) are seconds since the recording's first message (log time).
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from typing import Any

import numpy as np
from dockctl.host.recording.channels import JOINT_FIELDS
from dockctl.host.recording.errors import RecordingError
from dockctl.host.recording.reader import RecordedEvent, Recording


@dataclasses.dataclass(frozen=True)
class JointStats:
    """Max |value| and RMS of one joint's error or difference (unit in ``field``)."""

    field: str
    max_abs: float
    rms: float

    def as_dict(self) -> dict[str, float]:
        """JSON form."""
        return {"max_abs": self.max_abs, "rms": self.rms}


@dataclasses.dataclass(frozen=True)
class Tracking:
    """Setpoint − feedback per joint at the feedback times.

    Attributes:
        time_s: feedback times, seconds since motion start, shape (N,).
        error: setpoint − feedback, (N, 8), columns ``JOINT_FIELDS`` (mm / deg).
        stats: per joint max |error| and RMS (NaN if no sample).
    """

    time_s: np.ndarray
    error: np.ndarray
    stats: tuple[JointStats, ...]

    @property
    def samples(self) -> int:
        """Feedback samples that went into the statistics."""
        return len(self.time_s)


def check_window(rec: Recording, start_s: float | None, end_s: float | None) -> None:
    """Refuse a window that is negative, empty or starts after the recording ends.

    Raises:
        RecordingError: naming the value and the bound.
    """
    for name, value in (("--start-s", start_s), ("--end-s", end_s)):
        if value is not None and (not math.isfinite(value) or value < 0.0):
            raise RecordingError(f"{name} must be a finite number ≥ 0 s, got {value}")
    if start_s is not None and end_s is not None and end_s <= start_s:
        raise RecordingError(f"--end-s {end_s} must be greater than --start-s {start_s}")
    if start_s is not None and start_s > rec.duration_s:
        raise RecordingError(
            f"--start-s {start_s} is beyond the recording's duration {rec.duration_s:.3f} s"
        )


def window_mask(
    log_time_ns: np.ndarray, rec: Recording, start_s: float | None, end_s: float | None
) -> np.ndarray:
    """Boolean mask of rows whose log time lies in [start_s, end_s] since the first message."""
    rel_s = (log_time_ns - rec.start_time_ns) * 1e-9
    mask = np.ones(len(log_time_ns), dtype=bool)
    if start_s is not None:
        mask &= rel_s >= start_s
    if end_s is not None:
        mask &= rel_s <= end_s
    return mask


def motion_start_host_s(rec: Recording) -> float:
    """Host monotonic time (s) of motion_time_s = 0, else of the first feedback, else NaN."""
    sp = rec.setpoints
    if len(sp):
        return float(np.nanmin(sp.host_time_s - sp.motion_time_s))
    if len(rec.feedback):
        return float(np.nanmin(rec.feedback.host_time_s))
    return math.nan


def _stats(values: np.ndarray) -> tuple[JointStats, ...]:
    out = []
    for j, field in enumerate(JOINT_FIELDS):
        col = values[:, j] if values.size else np.empty(0)
        col = col[np.isfinite(col)]
        if col.size == 0:
            out.append(JointStats(field, math.nan, math.nan))
        else:
            out.append(
                JointStats(field, float(np.max(np.abs(col))), float(np.sqrt(np.mean(col**2))))
            )
    return tuple(out)


def _sorted_unique(t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(t, kind="stable")
    t, values = t[order], values[order]
    keep = np.concatenate(([True], np.diff(t) > 0)) if t.size else np.zeros(0, dtype=bool)
    return t[keep], values[keep]


def interpolate(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``values`` (rows at ``t_src``) at ``t_dst``."""
    t_src, values = _sorted_unique(t_src, values)
    out = np.empty((len(t_dst), values.shape[1]))
    for j in range(values.shape[1]):
        out[:, j] = np.interp(t_dst, t_src, values[:, j])
    return out


def tracking(rec: Recording, start_s: float | None = None, end_s: float | None = None) -> Tracking:
    """Setpoint − feedback per joint on the host clock, in an optional window.

    Args:
        rec: the recording.
        start_s, end_s: window, seconds since the first message (log time); None = open.

    Returns:
        The ``Tracking`` (empty with NaN statistics if there are no setpoints or feedback).
    """
    sp, fb = rec.setpoints, rec.feedback
    if len(sp) < 2 or len(fb) == 0:
        return Tracking(np.empty(0), np.empty((0, 8)), _stats(np.empty((0, 8))))
    mask = window_mask(fb.log_time_ns, rec, start_s, end_s)
    t_fb, pos_fb = fb.host_time_s[mask], fb.positions[mask]
    d_fb = np.asarray(fb.drive_time_s)[mask]
    # A recording holds one stream per motion (approach, dock, jog), each restarting its
    # motion time at 0. Inside a stream the feedback's drive time is the motion time of the
    # slot the drives applied, so setpoint and feedback are compared on the drives' clock
    # (the same pairing as the executor's following-error monitor), never on host receive
    # times (late delivery is not a tracking error) and never across the pause between two
    # streams (where an interpolated "setpoint" would be made up).
    t_sp, m_sp = np.asarray(sp.host_time_s), np.asarray(sp.motion_time_s)
    starts = np.flatnonzero(np.diff(m_sp) <= 0) + 1
    bounds = np.concatenate([[0], starts, [len(t_sp)]])
    inside = np.zeros(len(t_fb), dtype=bool)
    setpoint = np.full_like(pos_fb, np.nan)
    period = float(np.median(np.diff(m_sp))) if len(m_sp) > 1 else 0.0
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b - a < 2:
            continue
        seg = (t_fb >= np.nanmin(t_sp[a:b])) & (t_fb <= np.nanmax(t_sp[a:b]) + 0.5)
        seg &= (d_fb >= m_sp[a]) & (d_fb <= m_sp[b - 1])
        # a frame still carrying a pre-stream counter does not fit the host clock: drop it
        seg &= np.abs((t_fb - t_sp[a]) - (d_fb - m_sp[a])) < 64 * max(period, 1e-3)
        setpoint[seg] = interpolate(m_sp[a:b], sp.positions[a:b], d_fb[seg])
        inside |= seg
    t_fb, pos_fb, setpoint = t_fb[inside], pos_fb[inside], setpoint[inside]
    error = setpoint - pos_fb
    return Tracking(t_fb - motion_start_host_s(rec), error, _stats(error))


def final_feedback(rec: Recording) -> dict[str, float] | None:
    """The last feedback positions by field name, or None if there is no feedback."""
    if not len(rec.feedback):
        return None
    return dict(zip(JOINT_FIELDS, map(float, rec.feedback.positions[-1]), strict=True))


def event_dict(rec: Recording, event: RecordedEvent) -> dict[str, Any]:
    """JSON form of an event, with its time since the first message."""
    return {
        "t_s": round((event.log_time_ns - rec.start_time_ns) * 1e-9, 6),
        "kind": event.kind,
        "state": event.state,
        "reason": event.reason,
        "joint": event.joint,
        **dict(event.fields),
    }


def summary(
    rec: Recording, start_s: float | None = None, end_s: float | None = None
) -> dict[str, Any]:
    """Everything ``dockctl replay`` prints, as a JSON-ready dict."""
    check_window(rec, start_s, end_s)
    track = tracking(rec, start_s, end_s)
    events = [
        e for e in rec.events if window_mask(np.array([e.log_time_ns]), rec, start_s, end_s)[0]
    ]
    return {
        "path": str(rec.path),
        "duration_s": rec.duration_s,
        "window_s": None if start_s is None and end_s is None else [start_s, end_s],
        "salvaged": rec.salvaged,
        "salvage_reason": rec.salvage_reason,
        "messages_read": rec.messages_read,
        "bytes_read": rec.bytes_read,
        "size_bytes": rec.size_bytes,
        "metadata": dict(rec.metadata.get("dockctl", {})),
        "channels": dict(sorted(rec.channel_counts.items())),
        "tracking": {
            "samples": track.samples,
            "error": {s.field: s.as_dict() for s in track.stats},
        },
        "final_feedback": final_feedback(rec),
        "events": [event_dict(rec, e) for e in events],
    }


def compare(a: Recording, b: Recording) -> dict[str, Any]:
    """How run B differs from run A, as a JSON-ready dict.

    Feedback of B is interpolated at A's feedback times (time since each run's motion start),
    over the time both runs cover; the difference is A − B per joint.

    Raises:
        RecordingError: a recording has no feedback.
    """
    for rec in (a, b):
        if not len(rec.feedback):
            raise RecordingError(f"{rec.path} has no /joints/feedback to compare")
    ta = a.feedback.host_time_s - motion_start_host_s(a)
    tb = b.feedback.host_time_s - motion_start_host_s(b)
    overlap = (ta >= np.nanmin(tb)) & (ta <= np.nanmax(tb))
    diff = a.feedback.positions[overlap] - interpolate(tb, b.feedback.positions, ta[overlap])
    fa, fb = final_feedback(a), final_feedback(b)
    ca = Counter(e.signature() for e in a.events)
    cb = Counter(e.signature() for e in b.events)

    def listed(counter: Counter) -> list[dict[str, Any]]:
        return [
            {"kind": k, "state": s, "reason": r, "joint": j, "count": n}
            for (k, s, r, j), n in counter.items()
        ]

    return {
        "a": str(a.path),
        "b": str(b.path),
        "duration_s": {
            "a": a.duration_s,
            "b": b.duration_s,
            "b_minus_a": b.duration_s - a.duration_s,
        },
        "salvaged": {"a": a.salvaged, "b": b.salvaged},
        "common_samples": int(overlap.sum()),
        "feedback_difference": {s.field: s.as_dict() for s in _stats(diff)},
        "final_feedback": {
            "a": fa,
            "b": fb,
            "b_minus_a": {k: fb[k] - fa[k] for k in JOINT_FIELDS},
        },
        "events_only_in_a": listed(ca - cb),
        "events_only_in_b": listed(cb - ca),
    }


def recorded_profile(
    rec: Recording, start_s: float | None = None, end_s: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The recorded setpoints as a profile to stream again (``replay --execute``).

    Args:
        rec: the recording.
        start_s, end_s: window on the setpoints' log time, s since the first message.

    Returns:
        ``(t_s, positions)``: motion time rebased to start at 0 (s), strictly increasing, and
        the (N, 8) positions in ``JOINT_FIELDS`` order (mm / deg). Divide ``t_s`` by a rate
        ≤ 1 to slow it down.

    Raises:
        RecordingError: fewer than two setpoints in the window, or a non-finite position.
    """
    sp = rec.setpoints
    mask = window_mask(sp.log_time_ns, rec, start_s, end_s)
    t_s, positions = _sorted_unique(sp.motion_time_s[mask], sp.positions[mask])
    if len(t_s) < 2:
        raise RecordingError(f"{rec.path}: fewer than two setpoints to replay")
    if not np.isfinite(positions).all() or not np.isfinite(t_s).all():
        raise RecordingError(f"{rec.path}: a recorded setpoint is not a finite number")
    return t_s - t_s[0], positions
