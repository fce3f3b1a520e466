"""Fine-grid verification of a trajectory against every joint limit, and exact time scaling.

Every trajectory the planner returns or writes goes through :func:`verify` on a grid of at most
1 ms (ends included). Scaling all Δt by k (the same path, k times slower) divides joint velocity
by k, acceleration by k² and jerk by k³ and leaves positions alone, so the smallest k that makes
a shape feasible follows directly from the grid maxima (:func:`time_scale_factor`);
:func:`fit_to_limits` applies it and re-verifies.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from dockctl.host.errors import InputError, PlanningError, ReachError
from dockctl.host.planning.trajectory import Trajectory
from dockctl.protocol.joints import JOINT_NAMES

MAX_VERIFY_PERIOD_S = 0.001
LIMIT_KINDS = ("position", "velocity", "accel", "jerk")
DEFAULT_MARGIN = 1e-5
"""Relative head-room fit_to_limits leaves on velocity, acceleration and jerk."""
RATIO_NOISE = 1e-9
"""Ratios below this are rounding noise of a joint that does not move (treated as 0)."""
_UNIT_SUFFIX = ("", "/s", "/s²", "/s³")


@dataclass(frozen=True)
class LimitCheck:
    """The worst sample for one kind of limit.

    Attributes:
        kind: ``position``, ``velocity``, ``accel`` or ``jerk``.
        joint: the joint with the largest |value| / limit.
        worst_abs: its |value| (mm or deg per s^k).
        limit: its limit (same unit).
        worst_value: the signed value there.
        unit: e.g. ``mm/s³``.
        time_s: where it happens (trajectory time).
    """

    kind: str
    joint: str
    worst_abs: float
    limit: float
    unit: str
    time_s: float
    worst_value: float = 0.0

    @property
    def ratio(self) -> float:
        """worst_abs / limit (<= 1 holds the limit)."""
        return self.worst_abs / self.limit

    @property
    def ok(self) -> bool:
        """Whether the limit holds on the grid."""
        return self.worst_abs <= self.limit

    def __str__(self) -> str:
        verdict = "ok" if self.ok else "VIOLATED"
        return (
            f"{self.kind}: {self.joint} |{self.worst_abs:.6g}| {self.unit} vs limit {self.limit:g} "
            f"at t={self.time_s:.3f} s ({verdict})"
        )


@dataclass(frozen=True)
class Verification:
    """Result of :func:`verify`.

    Attributes:
        checks: one LimitCheck per kind (position, velocity, accel, jerk).
        abs_max: (4, 8) max |q_j^(k)| over the grid, native units.
        period_s: grid spacing used.
        n_samples: number of grid points.
    """

    checks: tuple[LimitCheck, ...]
    abs_max: np.ndarray
    period_s: float
    n_samples: int

    @property
    def ok(self) -> bool:
        """Every limit holds on the grid."""
        return all(c.ok for c in self.checks)

    @property
    def ratios(self) -> np.ndarray:
        """(4,) worst |value|/limit per kind."""
        return np.array([c.ratio for c in self.checks])

    def violations(self) -> list[LimitCheck]:
        """The failing checks."""
        return [c for c in self.checks if not c.ok]

    def raise_if_violated(self) -> None:
        """Refuse the trajectory with one line naming the worst violation.

        Raises:
            ReachError: a stroke is broken (``J7 would need -61.3 mm, stroke is ±50 mm (at
                t=12.345 s)``).
            PlanningError: a velocity, acceleration or jerk limit is broken.
        """
        pos = self.checks[0]
        if not pos.ok:
            raise ReachError(
                f"{pos.joint} would need {pos.worst_value:+.1f} {pos.unit}, stroke is "
                f"±{pos.limit:g} {pos.unit} (at t={pos.time_s:.3f} s)"
            )
        bad = self.violations()
        if bad:
            worst = max(bad, key=lambda c: c.ratio)
            raise PlanningError(f"trajectory breaks a limit: {worst}")


def verify(
    traj: Trajectory, period_s: float = MAX_VERIFY_PERIOD_S, chunk: int = 100_000
) -> Verification:
    """Check every joint's position, velocity, acceleration and jerk on a fine time grid.

    Args:
        traj: the trajectory.
        period_s: grid spacing, at most 1 ms; the end time is always included.
        chunk: samples per batch (bounds memory for long moves).

    Returns:
        The worst value and its time for every kind of limit.

    Raises:
        InputError: period_s not in (0, 1 ms].
    """
    if not 0 < period_s <= MAX_VERIFY_PERIOD_S:
        raise InputError(
            f"verification period must be in (0, {MAX_VERIFY_PERIOD_S}] s, got {period_s}"
        )
    mech = traj.mechanism
    limits = mech.limits_array()
    t_all = traj.time_grid(period_s)
    abs_max = np.full((4, 8), -1.0)
    arg_t = np.zeros((4, 8))
    signed = np.zeros((4, 8))
    cols = np.arange(8)
    for lo in range(0, t_all.size, chunk):
        t = t_all[lo : lo + chunk]
        jets = traj.joint_jets(t)
        for k, q in enumerate(jets):
            idx = np.argmax(np.abs(q), axis=0)
            vals = q[idx, cols]
            better = np.abs(vals) > abs_max[k]
            abs_max[k, better] = np.abs(vals[better])
            signed[k, better] = vals[better]
            arg_t[k, better] = t[idx[better]]
    checks = []
    for k, kind in enumerate(LIMIT_KINDS):
        r = abs_max[k] / limits[k]
        j = int(np.argmax(r))
        spec = mech.joints[j]
        checks.append(
            LimitCheck(
                kind=kind,
                joint=JOINT_NAMES[j],
                worst_abs=float(abs_max[k, j]),
                limit=float(limits[k, j]),
                unit=spec.unit + _UNIT_SUFFIX[k],
                time_s=float(arg_t[k, j]),
                worst_value=float(signed[k, j]),
            )
        )
    return Verification(
        checks=tuple(checks), abs_max=abs_max, period_s=period_s, n_samples=t_all.size
    )


def time_scale_factor(ratios: np.ndarray, allow_faster: bool = False) -> np.ndarray:
    """The smallest time stretch k that brings velocity, acceleration and jerk within limits.

    Args:
        ratios: (..., 4) max |q^(k)| / limit for k = 0..3 (Evaluation.ratios or
            Verification.ratios).
        allow_faster: if True, k may be below 1 (the tightest scaling, making some limit
            active); otherwise k >= 1.

    Returns:
        (...,) k; ``inf`` where the position limit is broken (no time scaling can fix it); 1
        for a shape that does not move at all.
    """
    r = np.asarray(ratios, dtype=float)
    r = np.where(r < RATIO_NOISE, 0.0, r)
    k = np.maximum.reduce([r[..., 1], np.sqrt(r[..., 2]), np.cbrt(r[..., 3])])
    if not allow_faster:
        k = np.maximum(k, 1.0)
    k = np.where(k > 0.0, k, 1.0)  # a shape that does not move needs no scaling
    return np.where(r[..., 0] > 1.0, np.inf, k)


def scaled(traj: Trajectory, k: float) -> Trajectory:
    """The same path with every knot (so T_total) multiplied by k."""
    if not (np.isfinite(k) and k > 0):
        raise InputError(f"time scale must be a positive finite number, got {k}")
    return replace(traj, knots_s=traj.knots_s * float(k))


def fit_to_limits(
    traj: Trajectory,
    allow_faster: bool = False,
    period_s: float = MAX_VERIFY_PERIOD_S,
    margin: float = DEFAULT_MARGIN,
    fractions: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> tuple[Trajectory, Verification, float]:
    """Time-scale a trajectory so that it holds every limit on the fine grid, and prove it.

    The k from the grid maxima is exact for the scaled image of the old grid; on the new 1 ms
    grid the maxima can differ by a hair, so the result is re-verified and nudged until it
    passes. The velocity, acceleration and jerk ratios are kept at or below 1/(1 + margin), which
    covers what a 1 ms grid can miss between samples (docs/planner.md, Constraints).

    Args:
        traj: the trajectory (shape and timing).
        allow_faster: also speed it up if it has slack (k < 1).
        period_s: verification grid spacing (<= 1 ms).
        margin: relative head-room left on the derivative limits (default 1e-5).
        fractions: the share of the velocity, acceleration and jerk limits to fit to, each in
            (0, 1] (default: the whole limit); the selection margins of ``host/planning/pace.py``.

    Returns:
        (scaled trajectory, its verification, the total factor k applied).

    Raises:
        ReachError: a stroke is broken, which no time scaling can fix.
        PlanningError: no passing scale was found.
    """
    if not 0.0 <= margin < 0.1:
        raise InputError(f"margin must be in [0, 0.1), got {margin}")
    share = np.concatenate([[1.0], np.asarray(fractions, dtype=float)])
    if share.shape != (4,) or not np.all((share > 0.0) & (share <= 1.0)):
        raise InputError(f"limit fractions must be three numbers in (0, 1], got {fractions}")
    check = verify(traj, period_s)
    if check.checks[0].ratio > 1.0:
        check.raise_if_violated()

    def within(c: Verification) -> bool:
        return c.ok and bool(np.all(c.ratios[1:] / share[1:] * (1.0 + margin) <= 1.0))
    k = float(time_scale_factor(check.ratios / share * (1.0 + margin), allow_faster=allow_faster))
    if k == 1.0 and within(check):
        return traj, check, 1.0
    k_total = 1.0
    for _ in range(8):
        traj = scaled(traj, k)
        k_total *= k
        check = verify(traj, period_s)
        if within(check):
            return traj, check, k_total
        k = float(time_scale_factor(check.ratios / share * (1.0 + margin))) * (1.0 + 1e-9)
    raise PlanningError(f"time scaling did not converge; last check: {check.checks}")
