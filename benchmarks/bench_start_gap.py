"""From reaching the start pose to the dock's first setpoint, read from docks' recordings.

Run: ``.venv/bin/python benchmarks/bench_start_gap.py recordings/*-dock.mcap``
(docks made with ``dockctl dock --scenario configs/scenarios/demo.yaml`` or ``--goal …``).

Both instants are frame times (``Message.timestamp``, converted to host time in the
recording), never when Python got round to a frame:

- the start pose is *reached* at the first ``/joints/feedback`` sample (TPDO1) after which no
  joint moves again by more than ``REST_MM`` / ``REST_DEG`` before the dock's stream starts:
  the end of the approach, or of homing's move to the park pose when there is no approach;
- the first setpoint *goes out* at the dock stream's slot 0 due time, the send stamp of its
  start SYNC (``/joints/setpoint`` row with motion time 0 of the last stream; the prefill
  before it is buffered, not executed).

Also printed: the dock's ``wall time`` event (homing, approach, planning, waiting, stream,
settle) and the load average now.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from dockctl.host.recording import read_recording

#: Movement below which a joint counts as at rest (a few counts of the 1 µm / 0.0004° feedback).
REST_MM = 0.003
REST_DEG = 0.002
_TOL = np.array([REST_DEG if j in (3, 7) else REST_MM for j in range(8)])


def start_gap(path: str) -> dict:
    """(reached, first setpoint, gap) in host seconds, and the wall-time split."""
    rec = read_recording(path)
    sp, fb = rec.setpoints, rec.feedback
    t = np.asarray(sp.motion_time_s)
    starts = [0] + [i for i in range(1, len(t)) if t[i] <= t[i - 1]]
    first_s = float(sp.host_time_s[starts[-1]])
    before = np.asarray(fb.host_time_s) < first_s
    times, pos = np.asarray(fb.host_time_s)[before], np.asarray(fb.positions)[before]
    final = pos[-1]
    moving = np.nonzero((np.abs(pos - final) > _TOL).any(axis=1))[0]
    reached_s = float(times[moving[-1] + 1]) if len(moving) else float(times[0])
    split = next((e.fields for e in rec.events if e.reason == "wall time"), {})
    return {"recording": path, "reached_s": reached_s, "first_setpoint_s": first_s,
            "gap_s": first_s - reached_s, "wall_time": dict(split)}


def main(paths: list[str]) -> int:
    for path in paths:
        print(json.dumps(start_gap(path)))
    print(f"load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
