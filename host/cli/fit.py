"""``dockctl fit FILE``: the current pose, the docking goal and their uncertainty, offline.

Reads a measurement file (docs/fitting.md), fits both segments and prints the current pose,
the goal (standoff) and contact poses, the residuals and the Monte Carlo 1 sigma; ``--json``
prints the whole result. Any refusal is one line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import PurePath

from dockctl.host.configuration.files import find_config
from dockctl.host.errors import InputError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``fit`` sub-command."""
    p = subparsers.add_parser(
        "fit", help="fit a measurement file: current pose, docking goal, residuals, 1 sigma",
        description="Fit the targets of a measurement file (docs/fitting.md) and print the "
        "moving segment's current pose, the docking goal (short of contact by the standoff), "
        "the per-point residuals and the goal's Monte Carlo 1 sigma. Offline: no bus.")
    p.add_argument("file", metavar="FILE", help="measurement file (YAML)")
    p.add_argument("--json", action="store_true", help="print the whole result as JSON")
    p.add_argument("--mechanism", metavar="FILE", help="mechanism YAML for the reach check "
                   "(default configs/mechanism.yaml)")
    p.add_argument("--encoder-pose", metavar="X,Y,Z,YAW,PITCH,ROLL",
                   help="the encoders' pose (mm, deg): refuse a fit that disagrees with it")
    p.add_argument("--residual-tolerance-mm", default="0.2", metavar="MM",
                   help="refuse a target farther than this from its fit (default 0.2)")
    p.add_argument("--trials", default="200", metavar="N",
                   help="Monte Carlo trials for the 1 sigma (default 200)")
    p.add_argument("--seed", default=None, metavar="N", help="Monte Carlo seed (default: "
                   "derived from the file's content, shown in the output)")
    p.add_argument("--machine", metavar="FILE", help="machine YAML whose final_pose "
                   "tolerances a target's detectable bump is compared with (default "
                   "configs/machine.yaml)")
    p.set_defaults(func=run_fit)


def _fmt_pose(values) -> str:
    return ", ".join(f"{v:.4f}" for v in values)


def run_fit(args: argparse.Namespace) -> int:
    """Parse, fit, print."""
    from dockctl.host.cli.args import parse_float, parse_int, parse_pose
    from dockctl.host.executor.config import load_machine_config
    from dockctl.host.fitting import load_measurement
    from dockctl.host.planning.mechanism import load_mechanism

    tolerance_mm = parse_float(args.residual_tolerance_mm, "residual-tolerance-mm", 0.0)
    trials = parse_int(args.trials, "trials", 2)
    if trials > 100_000:
        raise InputError(f"--trials: at most 100000, got {trials}")
    seed = None if args.seed is None else parse_int(args.seed, "seed", 0, 2**32 - 1)
    encoder = None if args.encoder_pose is None else parse_pose(args.encoder_pose,
                                                                "encoder-pose")
    # every file is read (and a bad one refused) before the fit's scipy is imported
    measurement = find_config(f"measurements/{PurePath(args.file).name}", args.file,
                              option="measurement").path  # as given, ./configs/, packaged
    m = load_measurement(measurement)
    tolerances = load_machine_config(args.machine).tolerances
    mechanism = load_mechanism(args.mechanism)  # None: found by find_config
    from dockctl.host.fitting import FitOptions, fit_measurement

    options = FitOptions(residual_tolerance_mm=tolerance_mm, trials=trials, seed=seed,
                         docking_tolerance_mm=tolerances.final_pose_mm,
                         docking_tolerance_deg=tolerances.final_pose_deg)
    result = fit_measurement(m, mechanism, options, encoder)
    if args.json:
        print(json.dumps(result.to_json(), indent=1))
        _warn_detectability(result)
        return 0
    for label, pose, sigma in (("current pose ", result.current_pose, result.current_sigma),
                               ("goal pose    ", result.goal_pose, result.goal_sigma)):
        print(f"{label} [{_fmt_pose(pose.as_array())}]  ± [{_fmt_pose(sigma)}]")
    print(f"contact pose  [{_fmt_pose(result.contact_pose.as_array())}]  "
          f"(standoff {result.standoff_mm:g} mm along the segment axis)")
    seed_from = "from the file's content" if result.seed_from_content else "given"
    print("  (x, y, z mm, yaw, pitch, roll deg; ± is the Monte Carlo 1 sigma over "
          f"{result.trials} trials, seed {result.seed} {seed_from})")
    for group in (result.reference, result.mating, result.moving):
        if group is None:
            continue
        worst = max(group.residuals, key=lambda r: r.residual_mm)
        unused = f", not measured: {', '.join(group.unused)}" if group.unused else ""
        print(f"{group.group:9s} residuals RMS {group.rms_mm:.4f} mm, max {group.max_mm:.4f} "
              f"mm ({worst.name}), {len(group.residuals)} points{unused}")
    if result.encoder_pose is not None:
        print(f"encoder pose agrees: {result.encoder_difference_mm:.4f} mm / "
              f"{result.encoder_difference_deg:.5f} deg apart")
    _print_detectability(result)
    _warn_detectability(result)
    return 0


def _print_detectability(result) -> None:
    from dockctl.host.fitting.reliability import ALPHA, POWER

    print(f"detectability (alpha {ALPHA:.1%}, power {POWER:.0%}): the smallest bump of each "
          "target this fit would have detected (MDB), and how far it moves the goal undetected")
    print(f"  {'target':12s} {'redundancy':>10s} {'MDB mm':>8s} {'goal mm':>8s} "
          f"{'goal deg':>9s}")
    for d in result.detectability:
        flag = "  > docking tolerance" if d.exceeds_tolerance else ""
        print(f"  {d.group[:3] + ' ' + d.name:12s} {d.redundancy:10.3f} {d.mdb_mm:8.3f} "
              f"{d.goal_shift_mm:8.4f} {d.goal_shift_deg:9.5f}{flag}")


def _warn_detectability(result) -> None:
    """One stderr line when a target's detectable bump moves the goal beyond tolerance."""
    over = [d for d in result.detectability if d.exceeds_tolerance]
    if not over:
        return
    worst = max(over, key=lambda d: d.goal_shift_mm)
    print(f"dockctl fit: warning: an undetected bump of its MDB on {len(over)} of "
          f"{len(result.detectability)} targets moves the goal by more than the docking "
          f"tolerance {result.docking_tolerance_mm:g} mm / {result.docking_tolerance_deg:g} "
          f"deg (worst {worst.group} {worst.name}: {worst.mdb_mm:.3f} mm moves it "
          f"{worst.goal_shift_mm:.3f} mm / {worst.goal_shift_deg:.4f} deg); add or spread "
          "targets, or measure them more accurately", file=sys.stderr)
