"""Joint setpoint profiles at the stream period: a planned trajectory sampled, a stored
profile resampled, and a jerk-limited straight line in pose space (jogs, the insertion, the
short moves onto a plan's or a replay's first joints).
"""

from __future__ import annotations

import math

import numpy as np
from dockctl.host.errors import InputError
from dockctl.host.executor.session import Session
from dockctl.host.planning import Pose, check_reachable, inverse
from ruckig import InputParameter, Result, Ruckig
from ruckig import Trajectory as RuckigTrajectory


def sample_trajectory(traj, period_s: float) -> np.ndarray:
    """Joint setpoints of a planned trajectory at the stream period (end held at T)."""
    T = traj.duration_s
    n = max(2, math.ceil(T / period_s - 1e-9) + 1)
    t = np.minimum(np.arange(n) * period_s, T)
    return np.asarray(traj.joint_jets(t)[0], dtype=float)


def resample_profile(times_s: np.ndarray, joints: np.ndarray, period_s: float) -> np.ndarray:
    """A stored profile (profile.csv) at the stream period (cubic spline if periods differ)."""
    T = float(times_s[-1])
    n = max(2, math.ceil(T / period_s - 1e-9) + 1)
    t = np.minimum(np.arange(n) * period_s, T)
    if len(times_s) == n and np.allclose(times_s, t, atol=1e-9):
        return np.asarray(joints, dtype=float)
    from scipy.interpolate import CubicSpline

    return CubicSpline(times_s, joints, axis=0, bc_type="clamped")(t)


def _ruckig_unit_profile(v: float, a: float, j: float, period_s: float) -> np.ndarray:
    """Rest-to-rest 0 → 1 of a path parameter, sampled at ``period_s`` (last sample = 1)."""
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [1.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = RuckigTrajectory(1)
    if Ruckig(1).calculate(inp, traj) not in (Result.Working, Result.Finished):
        raise InputError("ruckig could not time the jog")
    n = max(2, math.ceil(traj.duration / period_s) + 1)
    s = np.array([traj.at_time(min(k * period_s, traj.duration))[0][0] for k in range(n)])
    s[-1] = 1.0
    return s


def _derivative_excess(joints: np.ndarray, period_s: float, limits: np.ndarray) -> float:
    """Largest ratio |d^k q/dt^k| / limit_k (k = 1..3) of a sampled profile."""
    worst = 0.0
    d = joints
    for k in (1, 2, 3):
        d = np.diff(d, axis=0) / period_s
        if len(d):
            worst = max(worst, float(np.max(np.abs(d) / limits[:, k])))
    return worst


def pose_line_profile(session: Session, start: Pose, goal: Pose,
                      max_speed_mm_s: float | None = None) -> np.ndarray:
    """A jerk-limited straight line in pose space, as joint setpoints at the stream period.

    The path parameter follows ruckig's time-optimal rest-to-rest profile with limits scaled
    from the joints' limits; the sampled joint profile is checked against every limit and
    slowed until it holds. ``max_speed_mm_s`` caps the segment's speed along the line.

    Raises:
        ReachError: a pose on the line needs a joint beyond its stroke (named).
    """
    mech, period = session.mech, session.cfg.stream.period_s
    p0, p1 = start.as_array(), goal.as_array()
    s_fine = np.linspace(0.0, 1.0, 201)
    path = p0 + s_fine[:, None] * (p1 - p0)
    check_reachable(mech, path, "jog")
    q = inverse(mech, path)
    dq_ds = np.max(np.abs(np.gradient(q, s_fine, axis=0)), axis=0)
    limits = np.array([[js.limit(k) for k in range(4)] for js in mech.joints])
    moving = dq_ds > 1e-12
    if not moving.any():
        return inverse(mech, np.stack([p0, p1]))
    scale = 0.95
    for _ in range(8):
        v = scale * float(np.min(limits[moving, 1] / dq_ds[moving]))
        length_mm = float(np.linalg.norm(p1[:3] - p0[:3]))
        if max_speed_mm_s is not None and length_mm > 0.0:
            v = min(v, max_speed_mm_s / length_mm)
        a = scale * float(np.min(limits[moving, 2] / dq_ds[moving]))
        j = scale * float(np.min(limits[moving, 3] / dq_ds[moving]))
        s = _ruckig_unit_profile(v, a, j, period)
        joints = inverse(mech, p0 + s[:, None] * (p1 - p0))
        if _derivative_excess(joints, period, limits) <= 1.0:
            return joints
        scale *= 0.8
    raise InputError("could not time the jog within the joint limits")
