"""``dockctl plan``: plan a docking move and write profile.csv, plan.json and two figures.

Heavy modules (the optimisers, pymoo, scipy, matplotlib, rich) are imported only when a plan
is made, so that building the parser costs every other dockctl verb next to nothing. Every
option is parsed here rather than by argparse types, so that bad input (an unparseable
pose, NaN, an unknown algorithm, a bad number) becomes one line on stderr and exit code 2 through
the CLI framework, with nothing written.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from dockctl.host.cli.args import parse_float, parse_int, parse_pose
from dockctl.host.errors import InputError
from dockctl.host.optimise import (
    DEFAULT_ARCHIVE_SIZE,
    DEFAULT_ITERATIONS,
    DEFAULT_POPULATION,
    AlgorithmName,
)
from dockctl.host.optimise.selection import parse_select
from dockctl.host.planning.mechanism import load_mechanism
from dockctl.host.planning.output import DEFAULT_PERIOD_S, check_output_dir, write_plan
from dockctl.host.planning.pace import Margins
from dockctl.host.planning.scenario import load_scenario

if TYPE_CHECKING:
    from dockctl.host.planning.plan import PlanResult

MAX_PERIOD_S = 1.0
MIN_PERIOD_S = 1e-4
"""profile.csv rows are at least 0.1 ms apart (a 450 s move at 0.1 ms is 4.5 M rows)."""
MAX_POPULATION = 100_000
MAX_ITERATIONS = 100_000
MAX_EVALUATIONS = 100_000_000
"""population x iterations: about 1e8 evaluations is ~30 min of evaluator time here."""
MAX_ARCHIVE_SIZE = 100_000
MAX_SEED = 2**32 - 1
MAX_T_MAX_S = 86_400.0
SEEDING_CHOICES = ("ruckig", "none")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` sub-command."""
    p = subparsers.add_parser(
        "plan",
        help="plan a docking move (LC-SSA / SSA / NSGA-II) and write its per-axis profile",
        description="Plan a move from --start to --goal (or a --scenario file) and write "
        "DIR/profile.csv, plan.json, pareto.csv, pareto.png, joints.png atomically. Poses are "
        "X,Y,Z,YAW,PITCH,ROLL in mm and degrees (use --start=-1,2,... for a leading minus).",
    )
    p.add_argument("--start", metavar="X,Y,Z,YAW,PITCH,ROLL", help="start pose, mm and deg")
    p.add_argument("--goal", metavar="X,Y,Z,YAW,PITCH,ROLL", help="goal pose, mm and deg")
    p.add_argument("--scenario", metavar="FILE", help="scenario YAML (start_pose, goal_pose)")
    p.add_argument("--mechanism", metavar="FILE",
                   help="mechanism YAML (default: the scenario's, else configs/mechanism.yaml)")
    p.add_argument("--out", metavar="DIR", help="output directory (replaced atomically)")
    p.add_argument("--algorithm", default=AlgorithmName.LCSSA.value, metavar="NAME",
                   help="lcssa (default), ssa or nsga2")
    p.add_argument("--population", default=str(DEFAULT_POPULATION), metavar="N",
                   help=f"population size (default {DEFAULT_POPULATION})")
    p.add_argument("--iterations", default=str(DEFAULT_ITERATIONS), metavar="N",
                   help=f"iterations (default {DEFAULT_ITERATIONS})")
    p.add_argument("--seed", default="0", metavar="N", help="random seed (default 0)")
    p.add_argument("--t-max-s", default="450", metavar="S",
                   help="upper bound on the total time, s (default 450, paper section 3.1)")
    p.add_argument("--weights", default="1,1,1", metavar="W1,W2,W3",
                   help="selection weights of T_total, jerk_max, n_act (default 1,1,1, paper §3.1)")
    p.add_argument("--period-s", default=str(DEFAULT_PERIOD_S), metavar="S",
                   help=f"profile.csv sample period, s (default {DEFAULT_PERIOD_S})")
    p.add_argument("--seeding", default="ruckig", metavar="ruckig|none",
                   help="seed half the initial population with time-scaled shapes fitted to the "
                   "ruckig time-optimal profile (ruckig, default) or not at all (none)")
    p.add_argument("--archive-size", default=str(DEFAULT_ARCHIVE_SIZE), metavar="N",
                   help=f"Pareto archive bound (default {DEFAULT_ARCHIVE_SIZE}; 0 = unbounded)")
    p.add_argument("--select", default="margins", metavar="RULE",
                   help="which trajectory goes into profile.csv: margins (default, the fastest "
                   "Pareto shape timed to --margins, as dockctl dock runs it), average (paper "
                   "eq. 31), fastest, smoothest, easiest or index:K (row K of pareto.csv)")
    p.add_argument("--margins", default="1,0.9,0.8", metavar="V,A,J",
                   help="shares of every joint's velocity, acceleration and jerk limit the "
                   "margins rule may use (default 1,0.9,0.8, as configs/machine.yaml planning)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.set_defaults(func=run_plan)


def parse_weights(text: str) -> tuple[float, float, float]:
    """``W1,W2,W3`` -> three finite weights >= 0, not all zero."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise InputError(f"--weights: expected 3 comma-separated numbers, got {text!r}")
    try:
        weights = tuple(float(p) for p in parts)
    except ValueError:
        raise InputError(f"--weights: not numbers: {text!r}") from None
    if not all(math.isfinite(w) and w >= 0 for w in weights) or not any(weights):
        raise InputError(f"--weights: need finite numbers >= 0, not all zero, got {text!r}")
    return weights  # type: ignore[return-value]


def parse_margins(text: str) -> Margins:
    """``V,A,J`` -> the margins rule's shares of the velocity, acceleration and jerk limits."""
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3:
        raise InputError(f"--margins: expected 3 comma-separated fractions, got {text!r}")
    try:
        return Margins(*values)
    except InputError as err:
        raise InputError(f"--margins: {err}") from None


def parse_budget(population_text: str, iterations_text: str) -> tuple[int, int]:
    """--population and --iterations, each and their product within the bounds."""
    population = parse_int(population_text, "population", 4, MAX_POPULATION)
    iterations = parse_int(iterations_text, "iterations", 1, MAX_ITERATIONS)
    if population * iterations > MAX_EVALUATIONS:
        raise InputError(f"--population x --iterations = {population * iterations:,} "
                         f"evaluations is above the limit {MAX_EVALUATIONS:,}")
    return population, iterations


def _poses_and_mechanism(args: argparse.Namespace):
    if args.scenario is not None:
        if args.start is not None or args.goal is not None:
            raise InputError("give either --scenario or --start/--goal, not both")
        scenario = load_scenario(args.scenario)
        start, goal = scenario.start_pose, scenario.goal_pose
        mech_path = scenario.mechanism_path
    else:
        if args.start is None or args.goal is None:
            raise InputError("need --start and --goal (or --scenario FILE)")
        start, goal = parse_pose(args.start, "start"), parse_pose(args.goal, "goal")
        mech_path = None
    if args.mechanism is not None:
        mech_path = Path(args.mechanism)
    return start, goal, load_mechanism(mech_path)


def summary(result: PlanResult, out: Path | None) -> dict:
    """The short result shown on stdout (and with --json)."""
    sel = result.selected
    return {
        "objectives": {"T_total_s": sel.T_total_s, "jerk_max": sel.jerk_max, "n_act": sel.n_act},
        "bound_T_s": result.bound.T_bound_s,
        "ratio": result.ratio,
        "min_time_T_s": result.min_time.T_total_s,
        "t_max_s": result.t_max_s,
        "weights": list(result.weights),
        "pareto_size": int(len(result.pareto_F)),
        "select": result.select,
        "rule": result.margins.describe() if result.margins is not None else None,
        "selected_index": result.selected_index,
        "seeding": "ruckig" if result.seeding else "none",
        "archive_size": result.archive_size,
        "time_scale": sel.time_scale,
        "algorithm": result.algorithm,
        "seed": result.seed,
        "population": result.population,
        "iterations": result.iterations,
        "n_eval": result.n_eval,
        "out": str(out) if out is not None else None,
    }


def run_plan(args: argparse.Namespace) -> int:
    """Validate everything, plan, then write the outputs atomically."""
    try:
        algorithm = AlgorithmName(args.algorithm).value
    except ValueError:
        known = ", ".join(a.value for a in AlgorithmName)
        raise InputError(f"--algorithm: unknown {args.algorithm!r} (known: {known})") from None
    population, iterations = parse_budget(args.population, args.iterations)
    seed = parse_int(args.seed, "seed", 0, MAX_SEED)
    t_max_s = parse_float(args.t_max_s, "t-max-s", 0.0, MAX_T_MAX_S)
    period_s = parse_float(args.period_s, "period-s", 0.0, MAX_PERIOD_S, MIN_PERIOD_S)
    weights = parse_weights(args.weights)
    if args.seeding not in SEEDING_CHOICES:
        raise InputError(f"--seeding: expected ruckig or none, got {args.seeding!r}")
    archive_size = parse_int(args.archive_size, "archive-size", 0, MAX_ARCHIVE_SIZE)
    if 0 < archive_size < 3:
        raise InputError(f"--archive-size: must be 0 (unbounded) or >= 3 (one per objective), "
                         f"got {archive_size}")
    try:
        parse_select(args.select)
    except ValueError as err:
        raise InputError(f"--{err}") from None
    margins = parse_margins(args.margins)
    out = Path(args.out) if args.out is not None else None
    if out is not None:
        check_output_dir(out)
    start, goal, mechanism = _poses_and_mechanism(args)
    from dockctl.host.planning.problem import PlannerOptions  # heavy (pymoo): only when planning

    options = PlannerOptions(t_max_s=t_max_s)
    result = _plan_with_progress(
        start, goal, mechanism, algorithm, population, iterations, seed, options, weights,
        seeding=args.seeding == "ruckig", archive_size=archive_size, select=args.select,
        margins=margins)
    if out is not None:
        write_plan(result, out, period_s)
    info = summary(result, out)
    if args.json:
        print(json.dumps(info, indent=1))
    else:
        o = info["objectives"]
        print(f"T_total {o['T_total_s']:.3f} s, jerk_max {o['jerk_max']:.3f} mm/s³, "
              f"n_act {o['n_act']:.3f} ({info['select']} of {info['pareto_size']}, t_max "
              f"{info['t_max_s']:g} s); bound {info['bound_T_s']:.3f} s, ratio "
              f"{info['ratio']:.3f}; fastest {info['min_time_T_s']:.3f} s"
              + (f"; rule: {info['rule']}" if info.get("rule") else "")
              + (f"; written to {out}" if out is not None else ""))
    return 0


def _plan_with_progress(start, goal, mechanism, algorithm, population, iterations, seed,
                        options, weights, **switches) -> PlanResult:
    from dockctl.host.planning.plan import plan
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    console = Console(stderr=True)
    with Progress(
        "[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
        TimeElapsedColumn(), console=console, transient=True,
        disable=not sys.stderr.isatty(),
    ) as progress:
        task = progress.add_task(f"{algorithm} ×{population}", total=iterations)

        def tick(t: int, total: int, n_eval: int) -> None:
            progress.update(task, completed=t)

        return plan(start, goal, mechanism, algorithm, population, iterations, seed,
                    options=options, weights=weights, progress=tick, **switches)
