"""E-STOP latency: from the trip (e-stop frame sent) to all eight drives reporting quick stop.

In-process on the embedded virtual bus, during a real mode-7 stream: each round homes once,
then streams a 10 mm move, trips E-STOP 0.4 s in, records the latency (last EMCY 0x9000
received minus the e-stop frame's send time), resets, re-enables and repeats.

    .venv/bin/python benchmarks/bench_estop.py [--rounds 20]

Target: <= 20 ms on the virtual bus.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from dockctl.host.errors import MotionAborted  # noqa: E402
from dockctl.host.executor.config import load_machine_config  # noqa: E402
from dockctl.host.executor.home import home  # noqa: E402
from dockctl.host.executor.motion import measured_pose, run_stream  # noqa: E402
from dockctl.host.executor.profiles import pose_line_profile  # noqa: E402
from dockctl.host.executor.session import Session  # noqa: E402
from dockctl.host.planning import Pose, load_mechanism  # noqa: E402
from dockctl.host.transport.bus import BusConfig  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=20)
    args = ap.parse_args()
    sys.setswitchinterval(0.0005)
    mech, cfg = load_mechanism(), load_machine_config()
    drives = ROOT / "tests" / "executor" / "drives-near-zero.yaml"
    latencies = []
    with Session(BusConfig(None), cfg, mech, None, backend_config=str(drives)) as s:
        s.connect()
        s.enable()
        home(s)
        for _ in range(args.rounds):
            start, _ = measured_pose(s)
            sign = 1.0 if start.x_mm < mech.zero_pose.x_mm else -1.0
            goal = Pose.from_sequence(start.as_array() + [sign * 10.0, 0, 0, 0, 0, 0])
            sp = pose_line_profile(s, start, goal)
            sp[0] = s.axes.positions()
            t = threading.Timer(0.4, s.safety.trip, args=("benchmark e-stop",))
            t.start()
            try:
                run_stream(s, sp, goal, "bench")
            except MotionAborted:
                pass
            t.join()
            latencies.append(s.estop_latency_s)
            s.reset()
            time.sleep(0.2)
            s.enable()
    lat_ms = np.array(latencies) * 1000.0
    out = {
        "rounds": len(lat_ms),
        "latency_ms_p50": float(np.percentile(lat_ms, 50)),
        "latency_ms_p99": float(np.percentile(lat_ms, 99)),
        "latency_ms_max": float(lat_ms.max()),
        "latency_ms_all": [round(float(x), 3) for x in lat_ms],
        "load_average_1min": os.getloadavg()[0],
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
