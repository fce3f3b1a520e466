"""Dock pace: the default selection rule (``margins``) against the time-optimal bound, over seeds.

Run (all moves, seeds 0-9, about 10 min on 2 cores):
``.venv/bin/python benchmarks/bench_pace.py --json-out /tmp/pace.json``
Quick look: ``.venv/bin/python benchmarks/bench_pace.py --seeds 0,1 --moves demo,x2``.

Every run is the planning pipeline ``dockctl dock`` uses, without a bus: ``plan()`` with the
dock's budget and t_max from ``configs/machine.yaml`` ``planning`` (population 100,
150 iterations, t_max 100 s) and its default rule ``select="margins"``; the executed trajectory
is sampled at the stream period (``planning.stream.period_s`` = 10 ms) as the dock streams it
(``host/executor/profiles.py::sample_trajectory``), and its peak |v|, |a|, |jerk| are taken by
finite differences of those setpoints (with the drives holding before and after, as a recorded
``/joints/setpoint`` shows them), as the largest share of any joint's limit. Per move:

- the bound (ruckig, every joint rest to rest at its limits) and the joint that sets it,
- the default dock time and its ratio to the bound, min/max over the seeds and the spread
  (max - min) / min,
- the fastest verified Pareto point (full limits) as a ratio to the bound, worst over the seeds,
- the peak fractions of the sampled setpoints (worst over the seeds) and the plan's wall and
  CPU time (``time.process_time``, the benchmark's process: the load does not change it much).

``--recordings FILE.mcap ...`` instead reads real docks' recorded ``/joints/setpoint`` (each
streamed segment: approach, dock) and prints the same peak shares.

Moves: from the zero pose of the default platform (``configs/mechanism.yaml``) unless named
otherwise: a few mm, the move of ``dockctl dock --goal 506,159,1227,0.4,0.3,3.0``, the demo
scenario, the largest the strokes allow (190 mm of feed, and every linear joint near both ends
of its stroke), the paper scenario on ``configs/mechanism-paper-model.yaml`` and the Table 5
experiments on ``configs/studies/mechanism-paper-model-at-target.yaml``. The load
(``os.getloadavg``) is printed before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from dockctl.host.executor.config import load_machine_config  # noqa: E402
from dockctl.host.executor.profiles import sample_trajectory  # noqa: E402
from dockctl.host.planning import Pose, load_mechanism, load_scenario  # noqa: E402
from dockctl.host.planning.pace import DOCK_FREE_POINTS, Margins  # noqa: E402
from dockctl.host.planning.plan import plan  # noqa: E402
from dockctl.host.planning.problem import PlannerOptions  # noqa: E402

ZERO = (478.0, 143.0, 1215.0, 0.0, 0.0, 0.0)
DEFAULT_MECH = ROOT / "configs" / "mechanism.yaml"
PAPER_MECH = ROOT / "configs" / "mechanism-paper-model.yaml"
TARGET_MECH = ROOT / "configs" / "studies" / "mechanism-paper-model-at-target.yaml"


def _offset(d: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(z + v for z, v in zip(ZERO, d, strict=True))


MOVES = {
    # name: (start, goal, mechanism file) — poses in our frame, mm and deg
    "x0.5": (ZERO, _offset((0.5, 0, 0, 0, 0, 0)), DEFAULT_MECH),
    "x2": (ZERO, _offset((2.0, 0, 0, 0, 0, 0)), DEFAULT_MECH),
    "mix5": (ZERO, _offset((3.0, -2.0, 4.0, 0.1, -0.2, 0.5)), DEFAULT_MECH),
    "mix28": (ZERO, (506.0, 159.0, 1227.0, 0.4, 0.3, 3.0), DEFAULT_MECH),
    "demo": None,
    "x190": (_offset((-95, 0, 0, 0, 0, 0)), _offset((95, 0, 0, 0, 0, 0)), DEFAULT_MECH),
    "diag": (_offset((-95, -45, -45, 0, 0, -9)), _offset((95, 45, 45, 0, 0, 9)), DEFAULT_MECH),
    "pitch": (_offset((0, 0, 0, 0, -2.2, 0)), _offset((0, 0, 0, 0, 2.2, 0)), DEFAULT_MECH),
    "paper": None,
    "table5-1": None, "table5-2": None, "table5-3": None, "table5-4": None, "table5-5": None,
}
SCENARIO_MOVES = {"demo": ("demo.yaml", DEFAULT_MECH), "paper": ("paper.yaml", PAPER_MECH),
                  **{f"table5-{i}": (f"table5-{i}.yaml", TARGET_MECH) for i in range(1, 6)}}


def move(name: str):
    """(start Pose, goal Pose, Mechanism) of a named move."""
    if name in SCENARIO_MOVES:
        file, mech = SCENARIO_MOVES[name]
        sc = load_scenario(ROOT / "configs" / "scenarios" / file)
        return sc.start_pose, sc.goal_pose, load_mechanism(mech)
    start, goal, mech = MOVES[name]
    return Pose.from_sequence(start), Pose.from_sequence(goal), load_mechanism(mech)


def setpoint_peaks(traj, limits: np.ndarray, period_s: float) -> dict[str, float]:
    """Peak |v|, |a|, |jerk| of the streamed setpoints (finite differences), as shares."""
    q = sample_trajectory(traj, period_s)
    q = np.vstack([np.repeat(q[:1], 4, axis=0), q, np.repeat(q[-1:], 4, axis=0)])
    out = {}
    for k, name in ((1, "velocity"), (2, "accel"), (3, "jerk")):
        d = np.diff(q, k, axis=0) / period_s**k
        out[name] = float(np.max(np.abs(d).max(axis=0) / limits[k]))
    return out


def run_move(name: str, seeds: list[int], cfg, margins: Margins, n_free: int) -> dict:
    start, goal, mech = move(name)
    limits = mech.limits_array()
    rows = []
    for seed in seeds:
        t0, c0 = time.perf_counter(), time.process_time()
        r = plan(start, goal, mech, population=cfg.planning.population,
                 iterations=cfg.planning.iterations, seed=seed,
                 options=PlannerOptions(t_max_s=cfg.planning.t_max_s, n_free=n_free),
                 select="margins",
                 margins=margins)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        peaks = setpoint_peaks(r.selected.trajectory, limits, cfg.stream.period_s)
        rows.append({"seed": seed, "T_s": r.selected.T_total_s, "ratio": r.ratio,
                     "fastest_ratio": r.min_time.T_total_s / r.bound.T_bound_s,
                     "source_row": r.margins_source_index, "plan_wall_s": wall, "plan_cpu_s": cpu,
                     **peaks})
    T = [row["T_s"] for row in rows]
    r0 = plan_bound(start, goal, mech)
    return {"move": name, "bound_s": r0[0], "bound_joint": r0[1],
            "T_min_s": min(T), "T_max_s": max(T),
            "ratio_min": min(x["ratio"] for x in rows), "ratio_max": max(x["ratio"] for x in rows),
            "spread": (max(T) - min(T)) / min(T),
            "fastest_ratio_max": max(x["fastest_ratio"] for x in rows),
            "peak_velocity": max(x["velocity"] for x in rows),
            "peak_accel": max(x["accel"] for x in rows),
            "peak_jerk": max(x["jerk"] for x in rows),
            "plan_wall_s_max": max(x["plan_wall_s"] for x in rows),
            "plan_cpu_s_max": max(x["plan_cpu_s"] for x in rows), "runs": rows}


def plan_bound(start: Pose, goal: Pose, mech) -> tuple[float, str]:
    from dockctl.host.planning.bound import time_optimal_bound
    from dockctl.host.planning.kinematics import check_move_reachable
    from dockctl.protocol.joints import JOINT_NAMES

    qs, qg = check_move_reachable(mech, start.as_array(), goal.as_array())
    b = time_optimal_bound(qs, qg, mech.limits_array())
    return b.T_bound_s, JOINT_NAMES[b.slowest_joint]


def recording_peaks(path: str, mech_path: str) -> None:
    """Peak shares of the limits in a dock recording's ``/joints/setpoint``, per streamed
    segment (the trajectory clock restarts at each: approach, dock)."""
    from dockctl.host.recording.reader import read_recording

    from mcap.reader import make_reader

    rec = read_recording(path)
    sp = rec.setpoints
    with open(path, "rb") as f:  # every /plan in log order: one per streamed segment
        plans = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/plan"])]
    limits = load_mechanism(mech_path).limits_array()
    starts = [0, *(np.flatnonzero(np.diff(sp.motion_time_s) < 0) + 1), len(sp)]
    if len(plans) != len(starts) - 1:
        plans = [{}] * (len(starts) - 1)
    for a, b, doc in zip(starts[:-1], starts[1:], plans, strict=True):
        q, t = sp.positions[a:b], sp.motion_time_s[a:b]
        if b - a < 4:
            continue
        period = float(np.median(np.diff(t)))
        # the executor writes the drives' own position over the first setpoint (within the
        # encoder quantisation): it is compared with the segment's recorded plan's start and
        # replaced by it for the differences (the step is reported apart)
        step = float("nan")
        plan_start = doc.get("start_joints")
        if isinstance(plan_start, dict):
            start = np.array(list(plan_start.values()), dtype=float)
            step = float(np.max(np.abs(q[0] - start)))
            q = np.vstack([start[None], q[1:]])
        q = np.vstack([np.repeat(q[:1], 4, axis=0), q, np.repeat(q[-1:], 4, axis=0)])
        peaks = {name: float(np.max(np.abs(np.diff(q, k, axis=0) / period**k).max(axis=0)
                                    / limits[k]))
                 for k, name in ((1, "velocity"), (2, "accel"), (3, "jerk"))}
        print(f"{Path(path).name}: {doc.get('segment', 'segment')} of {t[-1] - t[0]:.2f} s "
              f"({b - a} setpoints at "
              f"{period * 1e3:.0f} ms): peak share of the limits |v| {peaks['velocity']:.3f} "
              f"|a| {peaks['accel']:.3f} |jerk| {peaks['jerk']:.3f}; first setpoint (the drives' "
              f"position) vs the plan's start: {step * 1e3:.1f} µm")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2,3,4,5,6,7,8,9")
    ap.add_argument("--moves", default=",".join(MOVES))
    ap.add_argument("--json-out")
    ap.add_argument("--free-points", type=int, default=DOCK_FREE_POINTS,
                    help=f"free control points (default {DOCK_FREE_POINTS}, the dock's; the "
                    "paper's layout has 5)")
    ap.add_argument("--recordings", nargs="+", metavar="MCAP", help="only: the peak shares of "
                    "the limits in these dock recordings' /joints/setpoint")
    ap.add_argument("--mechanism", default=str(DEFAULT_MECH), help="their mechanism file")
    args = ap.parse_args(argv)
    if args.recordings:
        for path in args.recordings:
            recording_peaks(path, args.mechanism)
        return 0
    seeds = [int(s) for s in args.seeds.split(",")]
    cfg = load_machine_config(ROOT / "configs" / "machine.yaml")
    margins = Margins(**cfg.planning.margins) if hasattr(cfg.planning, "margins") else Margins()
    print(f"load before: {os.getloadavg()}; margins: {margins.describe()}; budget "
          f"{cfg.planning.population} x {cfg.planning.iterations}, t_max {cfg.planning.t_max_s}, "
          f"{args.free_points} free control points")
    print(f"{'move':10} {'bound s':>8} {'by':>3} {'T min..max s':>15} {'ratio max':>9} "
          f"{'spread':>7} {'fastest':>8} {'|v|':>6} {'|a|':>6} {'|j|':>6} {'plan s':>6} {'cpu s':>6}")
    out = []
    for name in args.moves.split(","):
        res = run_move(name, seeds, cfg, margins, args.free_points)
        out.append(res)
        print(f"{name:10} {res['bound_s']:8.3f} {res['bound_joint']:>3} "
              f"{res['T_min_s']:7.3f}..{res['T_max_s']:<7.3f} {res['ratio_max']:9.4f} "
              f"{res['spread']:7.2%} {res['fastest_ratio_max']:8.4f} {res['peak_velocity']:6.3f} "
              f"{res['peak_accel']:6.3f} {res['peak_jerk']:6.3f} {res['plan_wall_s_max']:6.1f} "
              f"{res['plan_cpu_s_max']:6.2f}",
              flush=True)
    print(f"load after: {os.getloadavg()}")
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
