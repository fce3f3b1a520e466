"""A lower bound on the duration of any plan: the jerk-limited time-optimal rest-to-rest move.

Each joint alone, from its start to its goal value, at rest at both ends, under its own
|v|, |a|, |jerk| limits, is solved time-optimally by ruckig; no trajectory that moves every joint
from rest to rest within those limits can be faster than the slowest of these single-joint moves,
so ``T_bound = max_j T_j`` bounds every plan from below and ``T / T_bound >= 1`` measures how much
time a plan leaves on the table.

Only rest-to-rest targets are passed to ruckig: never intermediate waypoints (the community build
sends those to a cloud API). Its ``max_position`` is not enforced there either, so the position
extrema of every single-joint profile are checked here against the stroke.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dockctl.host.errors import PlanningError, ReachError
from dockctl.protocol.joints import JOINT_NAMES, JOINT_UNITS
from ruckig import InputParameter, Result, Ruckig, Trajectory

#: Tolerance on the position extrema of a time-optimal profile (mm or deg).
POSITION_TOLERANCE = 1e-9


@dataclass(frozen=True)
class TimeBound:
    """The time-optimal lower bound of one joint move.

    Attributes:
        T_bound_s: the slowest joint's time-optimal rest-to-rest duration, s.
        per_joint_s: each joint's own duration (8,), s.
        slowest_joint: 0-based index of the joint that sets the bound.
    """

    T_bound_s: float
    per_joint_s: tuple[float, ...]
    slowest_joint: int


def _rest_to_rest(distance: float, max_velocity: float, max_accel: float,
                  max_jerk: float) -> tuple[Result, Trajectory]:
    """ruckig's time-optimal move of one joint from rest at 0 to rest at ``distance``."""
    inp = InputParameter(1)
    inp.current_position = [0.0]
    inp.target_position = [float(distance)]
    inp.max_velocity = [float(max_velocity)]
    inp.max_acceleration = [float(max_accel)]
    inp.max_jerk = [float(max_jerk)]
    trajectory = Trajectory(1)
    return Ruckig(1).calculate(inp, trajectory), trajectory


def joint_time_optimal_s(distance: float, max_velocity: float, max_accel: float,
                         max_jerk: float) -> tuple[float, float, float]:
    """Time-optimal rest-to-rest duration of a single joint move by ``distance`` (ruckig).

    Returns:
        ``(duration_s, min_position, max_position)``, positions relative to the start.
    Raises:
        PlanningError: ruckig refuses the input (e.g. a non-positive limit).
    """
    result, trajectory = _rest_to_rest(distance, max_velocity, max_accel, max_jerk)
    if result not in (Result.Working, Result.Finished):
        raise PlanningError(f"ruckig cannot time a move of {distance} with limits "
                            f"v={max_velocity}, a={max_accel}, j={max_jerk}: {result}")
    extrema = trajectory.position_extrema[0]
    return float(trajectory.duration), float(extrema.min), float(extrema.max)


def time_optimal_profile(distance: float, max_velocity: float, max_accel: float,
                         max_jerk: float, n_samples: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Samples of the time-optimal rest-to-rest move of one joint (ruckig).

    Returns:
        ``(t_s, fraction)``: ``n_samples`` times from 0 to the duration and the position as a
        fraction of ``distance`` (0 -> 1), for seeding the optimiser with good shapes.
    """
    _, trajectory = _rest_to_rest(distance, max_velocity, max_accel, max_jerk)
    t = np.linspace(0.0, float(trajectory.duration), n_samples)
    pos = np.array([trajectory.at_time(float(ti))[0][0] for ti in t])
    return t, pos / float(distance)


def time_optimal_bound(start_joints: np.ndarray, goal_joints: np.ndarray,
                       limits: np.ndarray) -> TimeBound:
    """The jerk-limited time-optimal rest-to-rest bound of a joint move.

    Args:
        start_joints, goal_joints: (8,) joint values, mm / deg (CSV units).
        limits: (4, 8) rows half-stroke, |v|, |a|, |jerk| per joint, native units.
    Returns:
        The bound and every joint's own time.
    Raises:
        ReachError: an end point or the profile's position extrema leave the stroke.
    """
    start = np.asarray(start_joints, dtype=float)
    goal = np.asarray(goal_joints, dtype=float)
    times = []
    for j in range(start.shape[0]):
        half_stroke, v, a, jerk = limits[:, j]
        duration, lo, hi = joint_time_optimal_s(goal[j] - start[j], v, a, jerk)
        for value in (start[j] + lo, start[j] + hi):
            if abs(value) > half_stroke + POSITION_TOLERANCE:
                unit = JOINT_UNITS[j]
                raise ReachError(f"{JOINT_NAMES[j]} would need {value:+.1f} {unit}, "
                                 f"stroke is ±{half_stroke:g} {unit}")
        times.append(duration)
    slowest = int(np.argmax(times))
    return TimeBound(T_bound_s=float(times[slowest]), per_joint_s=tuple(times),
                     slowest_joint=slowest)
