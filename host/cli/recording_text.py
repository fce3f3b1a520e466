"""How ``dockctl replay`` and ``dockctl compare`` print a recording's summary and a comparison."""

from __future__ import annotations

import json
import math
from typing import Any


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def json_text(result: dict[str, Any]) -> str:
    return json.dumps(_clean(result), indent=2, allow_nan=False)


def _num(value: float | None, fmt: str = ".4g") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, fmt)


def format_summary(r: dict[str, Any]) -> str:
    lines = [f"recording {r['path']}"]
    meta = r["metadata"]
    if meta:
        lines.append(
            f"  made by dockctl {meta.get('version', '?')} {meta.get('verb', '?')}"
            f" at {meta.get('started_utc', '?')}: {meta.get('command_line', '')}"
        )
    lines.append(f"  duration {r['duration_s']:.3f} s, {r['messages_read']} messages")
    if r["window_s"]:
        a, b = r["window_s"]
        lines.append(f"  window {_num(a)} s .. {_num(b) if b is not None else 'end'} s")
    if r["salvaged"]:
        lines.append(
            f"  SALVAGED: {r['salvage_reason']}; read {r['messages_read']} messages from "
            f"{r['bytes_read']} of {r['size_bytes']} bytes"
        )
    lines.append("channels:")
    lines += [f"  {topic:<18} {n:>8}" for topic, n in r["channels"].items()]
    track = r["tracking"]
    lines.append(f"tracking error (setpoint - feedback, {track['samples']} samples):")
    lines.append(f"  {'joint':<8} {'max |err|':>11} {'RMS':>11}")
    for field, s in track["error"].items():
        joint, unit = field.split("_")
        lines.append(
            f"  {joint:<8} {_num(s['max_abs']):>7} {unit:<3} {_num(s['rms']):>7} {unit:<3}"
        )
    lines.append(f"events ({len(r['events'])}):")
    for e in r["events"]:
        extra = [f"state={e['state']}"] if e["state"] else []
        extra += [f"joint={e['joint']}"] if e["joint"] else []
        tail = f" ({', '.join(extra)})" if extra else ""
        lines.append(f"  {e['t_s']:9.3f} s  {e['kind']:<8} {e['reason']}{tail}")
    if "plot" in r:
        lines.append(f"plot: {r['plot']}")
    if "export" in r:
        e = r["export"]
        lines.append(f"exported {e['frames']} frames to {e['path']}")
    if "live" in r:
        lv = r["live"]
        lines.append(f"live: {lv['messages_sent']} messages served on {lv['url']}"
                     + ("" if lv["viewer"] else " (no viewer subscribed)"))
    if "can_replay" in r:
        c = r["can_replay"]
        lines.append(
            f"sent {c['frames_sent']} tx frames in {c['duration_s']:.3f} s (rate {c['rate']:g})"
        )
    return "\n".join(lines)


# -- compare ----------------------------------------------------------------------------------
def format_compare(r: dict[str, Any]) -> str:
    d = r["duration_s"]
    lines = [
        f"A {r['a']}",
        f"B {r['b']}",
        f"duration A {d['a']:.3f} s, B {d['b']:.3f} s, B - A {d['b_minus_a']:+.3f} s",
    ]
    for key in ("a", "b"):
        if r["salvaged"][key]:
            lines.append(f"  {key.upper()} was salvaged (truncated file)")
    lines.append(
        f"feedback difference A - B on a common time base ({r['common_samples']} samples):"
    )
    fa, fb, fd = (r["final_feedback"][k] for k in ("a", "b", "b_minus_a"))
    lines.append(
        f"  {'joint':<6} {'max |diff|':>10} {'RMS':>10} {'final A':>10} {'final B':>10}"
        f" {'B - A':>10}"
    )
    for field, s in r["feedback_difference"].items():
        joint, unit = field.split("_")
        lines.append(
            f"  {joint:<6} {_num(s['max_abs']):>10} {_num(s['rms']):>10} {_num(fa[field]):>10}"
            f" {_num(fb[field]):>10} {_num(fd[field]):>10} {unit}"
        )
    for key, title in (("events_only_in_a", "only in A"), ("events_only_in_b", "only in B")):
        events = r[key]
        lines.append(f"events {title} ({len(events)}):")
        for e in events:
            joint = f" joint={e['joint']}" if e["joint"] else ""
            state = f" state={e['state']}" if e["state"] else ""
            count = f" ×{e['count']}" if e["count"] > 1 else ""
            lines.append(f"  {e['kind']:<8} {e['reason']}{state}{joint}{count}")
    return "\n".join(lines)
