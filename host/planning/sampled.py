"""The limit check of a planned trajectory, for joint setpoints given as samples.

A recording holds setpoints, not a trajectory. They are checked as the drives will execute
them, from rest to rest: stroke on every sample, and velocity, acceleration and jerk as the
finite differences ``Δ^k q / T^k`` of the samples with the rest before the first and after the
last one included. For samples of any trajectory, ``Δ^k q / T^k`` is a weighted mean of
``q^(k)`` over ``k`` periods, so samples of a trajectory that holds a limit (a plan, verified on
the ≤ 1 ms grid by :func:`dockctl.host.planning.constraints.verify`) hold it here too, while a
step, a kink, a speed above the limit or a stream cut off mid-motion (the rest after it is
then a step) is found. Fitting a curve through the samples instead would add the fit's own
overshoot to the jerk and refuse samples of a plan at its limit.

The result is the planner's :class:`~dockctl.host.planning.constraints.Verification`, so the
refusal reads like a plan's.
"""

from __future__ import annotations

import numpy as np
from dockctl.host.errors import InputError
from dockctl.host.planning.constraints import LIMIT_KINDS, LimitCheck, Verification
from dockctl.host.planning.mechanism import Mechanism
from dockctl.protocol.joints import JOINT_NAMES

_UNIT_SUFFIX = ("", "/s", "/s²", "/s³")


def verify_samples(mech: Mechanism, joints: np.ndarray, period_s: float) -> Verification:
    """Check sampled setpoints (rest before and after) against every joint limit.

    Args:
        mech: the mechanism (its joint limits).
        joints: (N, 8) setpoints, one row per period, mm/deg.
        period_s: the sample period.

    Returns:
        The worst sample of each kind (``time_s`` is the sample's time from the first).

    Raises:
        InputError: not finite (N, 8) rows, or a period that is not positive.
    """
    q = np.asarray(joints, dtype=float)
    if q.ndim != 2 or q.shape[1] != 8 or len(q) < 2 or not np.isfinite(q).all():
        raise InputError("setpoints must be at least 2 finite rows of 8 joint positions")
    if not period_s > 0:
        raise InputError(f"sample period must be positive, got {period_s}")
    limits = mech.limits_array()
    padded = np.concatenate([np.repeat(q[:1], 3, axis=0), q, np.repeat(q[-1:], 3, axis=0)])
    series = [q]
    d = padded
    for _ in (1, 2, 3):
        d = np.diff(d, axis=0) / period_s
        series.append(d)
    abs_max = np.zeros((4, 8))
    checks = []
    for k, kind in enumerate(LIMIT_KINDS):
        values = series[k]
        idx = np.argmax(np.abs(values), axis=0)
        worst = values[idx, np.arange(8)]
        abs_max[k] = np.abs(worst)
        r = abs_max[k] / limits[k]
        j = int(np.argmax(r))
        # time of a difference sample: the padded series starts 3 periods before the first row
        offset = 0 if k == 0 else 3 - k / 2.0
        checks.append(LimitCheck(
            kind=kind, joint=JOINT_NAMES[j], worst_abs=float(abs_max[k, j]),
            limit=float(limits[k, j]), unit=mech.joints[j].unit + _UNIT_SUFFIX[k],
            time_s=float((idx[j] - offset) * period_s), worst_value=float(worst[j])))
    return Verification(checks=tuple(checks), abs_max=abs_max, period_s=period_s,
                        n_samples=len(q))
