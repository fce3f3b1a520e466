"""What a motion verb was asked, checked before anything moves (bad input: exit 2).

The command line parses the words; the checks that need the machine's configuration, the
mechanism or the planner's layout live here: a jog beyond the jog limit or of a joint alone
with a segment mounted, a time bound no trajectory fits in, a goal or start out of reach.
"""

from __future__ import annotations

from dataclasses import dataclass

from dockctl.host.errors import InputError
from dockctl.host.executor.config import MachineConfig
from dockctl.host.executor.dock import DockRequest
from dockctl.host.executor.dock_plan import PlannerSettings
from dockctl.host.executor.jog import POSE_AXES
from dockctl.host.planning import Pose, check_reachable
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.planning.pace import Margins
from dockctl.protocol.joints import JOINT_NAMES


@dataclass(frozen=True)
class JogRequest:
    """A checked jog: one joint alone (``joint``) or a pose axis (``axis``) by ``delta``."""

    delta: float
    joint: int | None = None
    axis: str | None = None


def jog_request(cfg: MachineConfig, axis: str, delta: float, unloaded: bool) -> JogRequest:
    """The jog asked for, refused (InputError) before anything moves, homing included."""
    if unloaded:
        if axis.upper() not in JOINT_NAMES:
            raise InputError(f"jog --unloaded needs a joint J1..J8, got {axis!r}")
        if cfg.segment_mounted:
            raise InputError(f"jog {axis.upper()} --unloaded refused: configuration says a "
                             "segment is mounted (segment_mounted: true)")
        return JogRequest(delta, joint=JOINT_NAMES.index(axis.upper()))
    if axis.lower() not in POSE_AXES:
        raise InputError(f"unknown jog axis {axis!r}: x, y, z (mm), yaw, pitch, roll (deg); "
                         "a single joint needs --unloaded")
    tol = cfg.tolerances
    limit = tol.jog_max_mm if POSE_AXES[axis.lower()] < 3 else tol.jog_max_deg
    if abs(delta) > limit:
        raise InputError(f"jog {axis} {delta:g}: beyond the jog limit ±{limit:g} "
                         "(configs/machine.yaml tolerances)")
    return JogRequest(delta, axis=axis.lower())


def planner_settings(cfg: MachineConfig, algorithm: str, seed: int, population: int | None,
                     iterations: int | None, t_max_s: float | None,
                     select: str | None) -> PlannerSettings:
    """The dock's planner settings: the given values, else configs/machine.yaml ``planning``."""
    plan = cfg.planning
    settings = PlannerSettings(
        algorithm=algorithm,
        population=plan.population if population is None else population,
        iterations=plan.iterations if iterations is None else iterations,
        seed=seed,
        t_max_s=plan.t_max_s if t_max_s is None else t_max_s,
        select=plan.select if select is None else select,
        margins=Margins(velocity=plan.velocity_fraction, accel=plan.accel_fraction,
                        jerk=plan.jerk_fraction))
    check_time_bound(settings.t_max_s)
    return settings


def check_time_bound(t_max_s: float) -> None:
    """A time bound no trajectory of the planner's layout fits in is bad input (exit 2),
    found here rather than after homing: every span lasts at least ``dt_min_s``."""
    from dockctl.host.planning.pace import DOCK_FREE_POINTS
    from dockctl.host.planning.problem import PlannerOptions
    from dockctl.host.planning.trajectory import Layout

    options = PlannerOptions(t_max_s=max(t_max_s, 1.0), n_free=DOCK_FREE_POINTS)
    spans = Layout(options.n_free).n_spans
    shortest = spans * options.dt_min_s
    if t_max_s <= shortest:
        raise InputError(f"--t-max-s {t_max_s:g}: no trajectory fits (its {spans} spans last "
                         f"at least {options.dt_min_s:g} s each: {shortest:g} s); give more "
                         f"than {shortest:g} s")


def dock_request(mech: Mechanism, goal: Pose, planner: PlannerSettings, start: Pose | None,
                 plan: object | None, home: bool) -> DockRequest:
    """The dock asked for, its goal (and start) within reach (InputError otherwise)."""
    check_reachable(mech, goal.as_array()[None, :], "goal")
    if start is not None:
        check_reachable(mech, start.as_array()[None, :], "start")
    return DockRequest(goal=goal, planner=planner, start=start, plan=plan, home=home)
