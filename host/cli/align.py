"""``dockctl align --measure CMD``: the measured fine alignment after a dock.

Runs CMD (any program that writes a measurement file to ``{out}``; ``{pose}`` is replaced by
the segment's pose, for the virtual tracker), fits it, and jogs the segment by the remaining
error until within ``fitting.align_tolerance_*`` or ``--max-iterations`` measurements
(docs/fitting.md). A correction above ``fitting.align_max_correction_*`` is a fault (exit 3);
ending outside the tolerance after the last measurement exits 3 too.
"""

from __future__ import annotations

import argparse
import json
import sys

from dockctl.host.cli.args import parse_choice, parse_int


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``align`` sub-command."""
    from dockctl.host.cli.common import add_machine_arguments

    p = subparsers.add_parser("align", help="measure, fit and jog until within tolerance")
    p.add_argument("--measure", required=True, metavar="CMD",
                   help="measurement command writing to {out} ({pose}: the segment's pose)")
    p.add_argument("--max-iterations", metavar="N",
                   help="measurements at most (default: configs/machine.yaml fitting)")
    p.add_argument("--target", default="contact", help="align to the fitted contact pose "
                   "(default: after a dock) or to the standoff pose (before the insertion)")
    p.add_argument("--home", action="store_true", help="home first (always when embedded)")
    add_machine_arguments(p)
    p.set_defaults(func=run_align)


def run_align(args) -> int:
    """Parse, align, print."""
    from dockctl.host.cli.common import command_run, configs
    from dockctl.host.executor.commands import align_command
    from dockctl.host.executor.align import align_settings
    from dockctl.host.fitting import AlignTarget

    mech, cfg = configs(args)
    iterations = None if args.max_iterations is None else \
        parse_int(args.max_iterations, "max-iterations", 1, 100)
    target = AlignTarget(parse_choice(args.target, "target", ("contact", "standoff")))
    settings = align_settings(cfg.fitting, iterations, target)
    run = align_command(command_run(args, mech, cfg), args.measure, settings, args.home)
    result = run.detail
    out = run.to_json()
    if args.json:
        print(json.dumps(out))
    else:
        for it in result.iterations:
            print(f"measurement {it.index}: error {it.error_mm:.4f} mm / {it.error_deg:.5f} deg"
                  f"{' -> jogged' if it.jogged else ''}")
        print(f"recording: {run.recording}")
    run.check()
    if not result.converged:
        last = result.iterations[-1]
        print(f"dockctl align: not within {settings.tolerance_mm:g} mm / "
              f"{settings.tolerance_deg:g} deg after {len(result.iterations)} measurements "
              f"({last.error_mm:.4f} mm / {last.error_deg:.5f} deg)", file=sys.stderr)
        return 3
    return 0
