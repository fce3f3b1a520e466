"""Position fitting accuracy against the virtual tracker's ground truth, and the align loop.

    .venv/bin/python benchmarks/bench_fit.py [--trials 200] [--align-runs 50] [--json-out F]

1. Fitted pose error: ``--trials`` independent noisy measurement files of the demo cell with
   8 targets per segment at 15 µm per coordinate (instrument frame given as a transform),
   each fitted; error of the current pose and of the goal against the truth.
   Target: <= 0.02 mm / 0.002 deg.
2. Monte Carlo 1 sigma (one file, ``--trials`` Monte Carlo trials) against the observed spread
   of the fits of part 1, per pose component. Target: within 20 %.
3. The same for the shipped demo cell (15 µm + 6 µm/m, instrument frame fitted to 5
   reference points), for context.
4. ``align`` with a fake mechanism that applies each jog exactly, from a 0.5 mm / 0.05 deg
   error in a random direction, ``--align-runs`` runs. Target: <= 0.02 mm in <= 3 iterations.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from dockctl.host.fitting import AlignSettings, FitOptions, align, fit_measurement
from dockctl.host.fitting import load_measurement
from dockctl.host.fitting.rigid import pose_difference
from dockctl.host.planning import load_mechanism, load_scenario
from dockctl.protocol.joints import POSE_AXES
from dockctl.virtual_axes.tracker import TrackerConfig, write_measurement

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = load_scenario(ROOT / "configs" / "scenarios" / "demo.yaml")
START = SCENARIO.start_pose.as_array()
GOAL = SCENARIO.goal_pose.as_array()
MECH = load_mechanism()
FIELDS = POSE_AXES
FIXED_15UM = replace(TrackerConfig(), noise_um=15.0, noise_per_m_um=0.0, stated_fixed_um=15.0,
                     stated_per_m_um=0.0, write_reference_points=False)


def _fits(config: TrackerConfig, n: int, tmp: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """Current-pose and goal errors (n, 6) of n independently noisy files; s per fit."""
    cur, goal = [], []
    t0 = time.perf_counter()
    for seed in range(1, n + 1):
        path = write_measurement(config, tuple(START), tmp / f"f{seed}.yaml", seed)
        fit = fit_measurement(load_measurement(path), MECH, FitOptions(trials=0))
        cur.append(pose_difference(fit.current_pose.as_array(), START))
        goal.append(pose_difference(fit.goal_pose.as_array(), GOAL))
    return np.array(cur), np.array(goal), (time.perf_counter() - t0) / n


def _accuracy(name: str, config: TrackerConfig, trials: int, tmp: Path) -> dict:
    cur, goal, per_fit_s = _fits(config, trials, tmp)
    path = write_measurement(config, tuple(START), tmp / "mc.yaml", 0)
    t0 = time.perf_counter()
    mc = fit_measurement(load_measurement(path), MECH, FitOptions(trials=trials, seed=0))
    mc_s = time.perf_counter() - t0
    out = {"cell": name, "fits": trials, "s_per_fit": per_fit_s, "s_per_fit_with_mc": mc_s}
    print(f"\n== {name}: {trials} noisy files; write + load + fit {1e3 * per_fit_s:.1f} ms, "
          f"with {trials}-trial Monte Carlo {mc_s:.2f} s")
    for label, err, sigma in (("current", cur, mc.current_sigma), ("goal", goal, mc.goal_sigma)):
        rms = np.sqrt(np.mean(err**2, axis=0))
        spread = err.std(axis=0, ddof=1)
        ratio = np.array(sigma) / spread
        pos = np.linalg.norm(err[:, :3], axis=1)
        ang = np.abs(err[:, 3:]).max(axis=1)
        print(f"{label:8s} RMS error  " + " ".join(f"{f}={v:.4f}" for f, v in zip(FIELDS, rms)))
        print(f"{label:8s} |Δxyz| RMS {np.sqrt(np.mean(pos**2)):.4f} mm, p95 "
              f"{np.percentile(pos, 95):.4f} mm; max|Δangle| RMS {np.sqrt(np.mean(ang**2)):.5f}"
              f" deg, p95 {np.percentile(ang, 95):.5f} deg")
        print(f"{label:8s} MC sigma / observed spread " + " ".join(
            f"{f}={v:.3f}" for f, v in zip(FIELDS, ratio)))
        out[label] = {"rms": rms.tolist(), "spread": spread.tolist(), "mc_sigma": list(sigma),
                      "sigma_over_spread": ratio.tolist(),
                      "pos_rms_mm": float(np.sqrt(np.mean(pos**2))),
                      "pos_p95_mm": float(np.percentile(pos, 95)),
                      "ang_rms_deg": float(np.sqrt(np.mean(ang**2))),
                      "ang_p95_deg": float(np.percentile(ang, 95))}
    return out


def _align(runs: int, tmp: Path, settings: AlignSettings = AlignSettings()) -> dict:
    rng = np.random.default_rng(0)
    iterations, final_mm, final_deg, converged = [], [], [], 0
    for run in range(runs):
        d_pos = rng.normal(size=3)
        d_ang = rng.normal(size=3)
        pose = GOAL + np.concatenate([0.5 * d_pos / np.linalg.norm(d_pos),
                                      0.05 * d_ang / np.abs(d_ang).max()])
        state = {"pose": pose, "n": 0}

        def measure() -> Path:
            state["n"] += 1
            return write_measurement(FIXED_15UM, tuple(state["pose"]),
                                     tmp / f"a{run}-{state['n']}.yaml", 1000 * run + state["n"])

        def jog(delta) -> None:
            state["pose"] = state["pose"] + delta.as_array()

        result = align(measure, jog, MECH, settings)
        err = pose_difference(state["pose"], GOAL)
        iterations.append(len(result.iterations))
        final_mm.append(float(np.linalg.norm(err[:3])))
        final_deg.append(float(np.abs(err[3:]).max()))
        converged += result.converged
    print(f"\n== align: {runs} runs from 0.5 mm / 0.05 deg, tolerance "
          f"{settings.tolerance_mm} mm / {settings.tolerance_deg} deg, stop_fraction "
          f"{settings.stop_fraction}, fuse {settings.fuse}")
    print(f"converged {converged}/{runs}; measurements per run: "
          + ", ".join(f"{k}: {iterations.count(k)}" for k in sorted(set(iterations))))
    within = sum(v <= settings.tolerance_mm for v in final_mm)
    print(f"true final error: max {max(final_mm):.4f} mm, mean {np.mean(final_mm):.4f} mm, "
          f"<= {settings.tolerance_mm} mm in {within}/{runs} runs; max angle "
          f"{max(final_deg):.5f} deg")
    return {"runs": runs, "converged": converged, "true_within": within, "iterations": iterations,
            "final_mm": final_mm, "final_deg": final_deg}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--align-runs", type=int, default=50)
    ap.add_argument("--json-out", type=Path)
    args = ap.parse_args()
    print("load before: %.2f %.2f %.2f" % os.getloadavg())
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        report = {"fixed_15um": _accuracy("8 targets, 15 µm, frame given", FIXED_15UM,
                                          args.trials, tmp),
                  "demo": _accuracy("demo cell, 15 µm + 6 µm/m, 5 reference points",
                                    TrackerConfig(), args.trials, tmp),
                  "align": _align(args.align_runs, tmp),
                  "align_latest_only": _align(args.align_runs, tmp, AlignSettings(
                      fuse=False, stop_fraction=1.0))}
    print("load after: %.2f %.2f %.2f" % os.getloadavg())
    if args.json_out:
        args.json_out.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
