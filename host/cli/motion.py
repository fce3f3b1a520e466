"""``dockctl home | jog | dock``: parse, call one command of the executor, print its result.

With no bus options the virtual axes run embedded in this process (fresh drives every time:
``dock`` and ``jog`` home them first). With a shared bus (udp_multicast on the interface-local
group, vcan, real hardware) the drives keep their state between commands.
"""

from __future__ import annotations

import argparse
import json

from dockctl.host.cli.args import parse_choice, parse_float, parse_int, parse_pose
from dockctl.host.cli.common import add_machine_arguments, command_run, configs, progress_bar
from dockctl.host.errors import InputError
from dockctl.host.executor.commands import (
    dock_command,
    dock_from_fit_command,
    fit_for_dock,
    home_command,
    jog_command,
)
from dockctl.host.executor.dock import ALGORITHMS, POSE_KEYS, DockRequest, PlannerSettings
from dockctl.host.executor.requests import dock_request, jog_request, planner_settings
from dockctl.host.executor.sections import DOCK_SELECT
from dockctl.host.planning import Pose, load_scenario
from dockctl.host.planning.output import load_plan
from dockctl.protocol.joints import JOINT_NAMES

#: Upper bounds of the planner options (a population of 1e9 is a typo, not a plan).
MAX_POPULATION = 5000
MAX_ITERATIONS = 20000


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add home, jog and dock."""
    p = subparsers.add_parser("home", help="home the joints (CiA 402 homing), then go to zero")
    p.add_argument("--joints", metavar="J1,J5,...", help="only these joints (pairs are added "
                   "while a segment is mounted)")
    add_machine_arguments(p)
    p.set_defaults(func=run_home)

    p = subparsers.add_parser("jog", help="jerk-limited pose jog, or one joint with --unloaded")
    p.add_argument("axis", help="x, y, z (mm), yaw, pitch, roll (deg), or J1..J8 with --unloaded")
    p.add_argument("delta", help="distance, mm or deg (e.g. +2, -0.5)")
    p.add_argument("--unloaded", action="store_true", help="move one joint alone (no segment)")
    p.add_argument("--home", action="store_true", help="home first")
    add_machine_arguments(p)
    p.set_defaults(func=run_jog)

    p = subparsers.add_parser("dock", help="plan from the measured pose, stream, verify")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--goal", metavar="X,Y,Z,YAW,PITCH,ROLL", help="goal pose, mm and deg")
    src.add_argument("--scenario", metavar="FILE", help="scenario YAML: approach start_pose, "
                     "then dock to goal_pose")
    src.add_argument("--plan", metavar="DIR", help="a plan written by dockctl plan")
    src.add_argument("--goal-from", metavar="FILE", help="measurement file (docs/fitting.md): "
                     "dock to the fitted standoff pose, then insert slowly to contact")
    p.add_argument("--home", action="store_true", help="home first (always when embedded)")
    p.add_argument("--algorithm", default="lcssa", help="lcssa (default), ssa or nsga2")
    p.add_argument("--population", metavar="N", help="default: configs/machine.yaml planning")
    p.add_argument("--iterations", metavar="N", help="default: configs/machine.yaml planning")
    p.add_argument("--seed", default="0", metavar="N")
    p.add_argument("--t-max-s", metavar="S", help="upper time bound, s (default: "
                   "configs/machine.yaml planning.t_max_s = 100)")
    p.add_argument("--select", choices=DOCK_SELECT, help="margins: the fastest trajectory "
                   "within configs/machine.yaml planning's fractions of every limit (default); "
                   "average: the paper's average-optimal point; fastest: at the limits")
    add_machine_arguments(p)
    p.set_defaults(func=run_dock)


def _joints(text: str | None) -> list[int] | None:
    """``--joints J1,J5``: joint indices (None: all)."""
    if not text:
        return None
    names = [s.strip().upper() for s in text.split(",") if s.strip()]
    bad = [n for n in names if n not in JOINT_NAMES]
    if bad or not names:
        raise InputError(f"--joints {text!r}: unknown joint(s) {', '.join(bad)} (J1..J8)")
    return [JOINT_NAMES.index(n) for n in names]


def run_home(args) -> int:
    mech, cfg = configs(args)
    joints = _joints(args.joints)
    result = home_command(command_run(args, mech, cfg), joints)
    print(json.dumps(result.to_json()) if args.json else
          f"homed {', '.join(result.fields['homed'])}; recording {result.recording}")
    result.check()
    return 0


def run_jog(args) -> int:
    mech, cfg = configs(args)
    delta = parse_float(args.delta, "delta", above=-1e9)
    request = jog_request(cfg, args.axis.strip(), delta, args.unloaded)
    result = jog_command(command_run(args, mech, cfg), request, args.home)
    print(json.dumps(result.to_json()) if args.json else
          f"jog done: pose {result.detail}; recording {result.recording}")
    result.check()
    return 0


def _planner_settings(args, cfg) -> PlannerSettings:
    """The dock's planner settings, every value checked before anything starts."""
    algorithm = parse_choice(args.algorithm, "algorithm", ALGORITHMS)
    population = None if args.population is None else \
        parse_int(args.population, "population", 4, MAX_POPULATION)
    iterations = None if args.iterations is None else \
        parse_int(args.iterations, "iterations", 1, MAX_ITERATIONS)
    seed = parse_int(args.seed, "seed", 0, 2**32 - 1)
    t_max_s = None if args.t_max_s is None else \
        parse_float(args.t_max_s, "t-max-s", above=0.0, maximum=3600.0)
    return planner_settings(cfg, algorithm, seed, population, iterations, t_max_s, args.select)


def _dock_request(args, mech, cfg) -> DockRequest:
    """Everything ``dock`` was asked, parsed and checked (reach included): exit 2 otherwise."""
    start = loaded = None
    if args.scenario:
        scenario = load_scenario(args.scenario)
        goal, start = scenario.goal_pose, scenario.start_pose
    elif args.plan:
        loaded = load_plan(args.plan)
        goal = Pose.from_sequence([loaded.document["goal_pose"][k] for k in POSE_KEYS])
    else:
        goal = parse_pose(args.goal, "goal")
    return dock_request(mech, goal, _planner_settings(args, cfg), start, loaded, args.home)


def _print_pose_error(out: dict) -> None:
    print("final pose error: " + ", ".join(
        f"{k} {v:+.4f}" for k, v in out["final_pose_error"].items()))


def run_dock(args) -> int:
    mech, cfg = configs(args)
    if args.goal_from:
        planner = _planner_settings(args, cfg)
        fitted = fit_for_dock(mech, cfg, args.goal_from)
        result = dock_from_fit_command(command_run(args, mech, cfg), fitted, args.goal_from,
                                       planner, args.home, progress_bar)
    else:
        request = _dock_request(args, mech, cfg)
        result = dock_command(command_run(args, mech, cfg), request, progress_bar)
    out = result.to_json()
    if args.json:
        print(json.dumps(out))
    elif args.goal_from:
        print(f"dock done: {out['dock_time_s']:.2f} s to the standoff pose, "
              f"{out['insertion_time_s']:.2f} s insertion")
        _print_pose_error(out)
        print(f"recording: {result.recording}")
    else:
        print(f"dock done in {out['total_time_s']:.2f} s (planned {out['planned_time_s']:.2f} s)")
        print("max following error: " + ", ".join(
            f"{k} {v:.4f}" for k, v in out["max_following_error"].items()))
        _print_pose_error(out)
        if "wall_time_split_s" in out:
            print(f"wall time {out['wall_time_s']:.1f} s: " + ", ".join(
                f"{k} {v:.2f} s" for k, v in out["wall_time_split_s"].items()))
        print(f"recording: {result.recording}")
    result.check()
    return 0
