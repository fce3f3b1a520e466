"""The trajectory model: a clamped quintic B-spline in pose space, timed by its knots.

Decision vector (one row of X), for ``n_free`` free control points (default 5)::

    x = [ s_0x s_0y s_0z s_0yaw s_0pitch s_0roll, s_1x ..., s_{n_free}roll,  Δt_0 ... Δt_{n_free} ]
          \\_____ 6 (n_free + 1) shape increments, in (0, 1] _________/  \\_ n_free+1 spans, s _/

Interval-proportional mapping (paper §2.3.1, honest reading, docs/planner.md): per pose
coordinate d, free control point i (0-based) is
``c_i = start + (s_0 + ... + s_i) / (s_0 + ... + s_{n_free}) · (goal - start)``, so the free
points are strictly ordered between start and goal; the extra increment s_{n_free} is the gap
between the last free point and the goal (the literal formula would put it *on* the goal).
Control points: 3 × start, the n_free free points, 3 × goal. Knots: 6 zeros, the cumulative
Δt, 6 × T_total, so T_total = ΣΔt and the spline parameter is time in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from dockctl.host.errors import InputError
from dockctl.host.planning import bspline
from dockctl.host.planning.kinematics import inverse_jets
from dockctl.host.planning.mechanism import Mechanism

DEFAULT_N_FREE = 5
SHAPE_MIN = 1e-3
"""Lower bound of a shape increment (keeps the mapping's denominator away from zero)."""


@dataclass(frozen=True)
class Layout:
    """Where everything sits in a decision vector.

    Attributes:
        n_free: number of free control points.
    """

    n_free: int = DEFAULT_N_FREE

    def __post_init__(self) -> None:
        if not isinstance(self.n_free, int) or self.n_free < 1:
            raise InputError(f"n_free must be an integer >= 1, got {self.n_free!r}")

    @property
    def n_spans(self) -> int:
        """Number of knot spans = number of time increments."""
        return self.n_free + 1

    @property
    def n_shape(self) -> int:
        """Number of shape increments (6 per span)."""
        return 6 * self.n_spans

    @property
    def n_var(self) -> int:
        """Length of the decision vector."""
        return self.n_shape + self.n_spans

    @property
    def n_control(self) -> int:
        """Number of control points (n_free + 6)."""
        return self.n_free + 6

    @property
    def shape_slice(self) -> slice:
        """The shape increments in x."""
        return slice(0, self.n_shape)

    @property
    def time_slice(self) -> slice:
        """The time increments Δt (s) in x."""
        return slice(self.n_shape, self.n_var)

    def bounds(self, t_max_s: float, dt_min_s: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
        """Box bounds (xl, xu): shape increments in [SHAPE_MIN, 1], Δt in [dt_min_s, t_max_s]."""
        xl = np.concatenate([np.full(self.n_shape, SHAPE_MIN), np.full(self.n_spans, dt_min_s)])
        xu = np.concatenate([np.ones(self.n_shape), np.full(self.n_spans, float(t_max_s))])
        return xl, xu


def control_points(
    layout: Layout, start: np.ndarray, goal: np.ndarray, X: np.ndarray
) -> np.ndarray:
    """Control points of a batch of decision vectors.

    Args:
        layout: the decision-vector layout.
        start, goal: (6,) poses, mm and deg.
        X: (N, n_var) decision vectors.

    Returns:
        (N, n_free + 6, 6) control points, mm and deg.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    n = X.shape[0]
    s = np.maximum(X[:, layout.shape_slice].reshape(n, layout.n_spans, 6), SHAPE_MIN * 1e-3)
    cum = np.cumsum(s, axis=1)
    frac = cum[:, :-1] / cum[:, -1:]  # (N, n_free, 6) in (0, 1)
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    free = start + frac * (goal - start)
    return np.concatenate(
        [np.broadcast_to(start, (n, 3, 6)), free, np.broadcast_to(goal, (n, 3, 6))], axis=1
    )


def time_increments(layout: Layout, X: np.ndarray) -> np.ndarray:
    """The Δt block (N, n_spans), s."""
    return np.atleast_2d(np.asarray(X, dtype=float))[:, layout.time_slice]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One decoded trajectory: pose spline and the mechanism it drives.

    Attributes:
        mechanism: the mechanism (for joint values).
        control_mm_deg: (n_ctrl, 6) control points, mm and deg.
        knots_s: (n_ctrl + 6,) knot vector, s.
    """

    mechanism: Mechanism
    control_mm_deg: np.ndarray
    knots_s: np.ndarray
    _coef: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "control_mm_deg", np.asarray(self.control_mm_deg, dtype=float))
        object.__setattr__(self, "knots_s", np.asarray(self.knots_s, dtype=float))
        coef, _ = bspline.span_polynomials(self.knots_s[None], self.control_mm_deg[None])
        object.__setattr__(self, "_coef", coef[0])

    @property
    def duration_s(self) -> float:
        """Total time T_total, s."""
        return float(self.knots_s[-1])

    def pose_jets(self, t_s: np.ndarray) -> list[np.ndarray]:
        """Pose and its 1st-3rd time derivatives at times t_s: four arrays (P, 6)."""
        return bspline.evaluate_at_times(self._coef, self.knots_s, np.asarray(t_s, dtype=float))

    def joint_jets(self, t_s: np.ndarray) -> list[np.ndarray]:
        """Joints J1..J8 and their 1st-3rd derivatives: four arrays (P, 8), mm (deg) per s^k."""
        return inverse_jets(self.mechanism, tuple(self.pose_jets(t_s)))

    def time_grid(self, period_s: float) -> np.ndarray:
        """Times 0, period, 2·period, ... and the end time exactly (inclusive), s."""
        if not period_s > 0:
            raise InputError(f"period must be positive, got {period_s} s")
        n = int(np.floor(self.duration_s / period_s + 1e-9))
        t = np.arange(n + 1) * period_s
        if self.duration_s - t[-1] > 1e-9:
            t = np.append(t, self.duration_s)
        else:
            t[-1] = self.duration_s
        return t


def decode(
    mech: Mechanism, layout: Layout, start: np.ndarray, goal: np.ndarray, x: np.ndarray
) -> Trajectory:
    """The trajectory of one decision vector.

    Raises:
        InputError: wrong length, a non-finite entry or a non-positive Δt.
    """
    x = np.asarray(x, dtype=float).ravel()
    if x.size != layout.n_var:
        raise InputError(f"decision vector needs {layout.n_var} values, got {x.size}")
    if not np.all(np.isfinite(x)):
        raise InputError("decision vector has a non-finite entry")
    dt = x[layout.time_slice]
    if np.any(dt <= 0):
        raise InputError(f"time increments must be positive, got {dt.tolist()}")
    ctrl = control_points(layout, start, goal, x[None])[0]
    knots = bspline.clamped_knots(dt[None])[0]
    return Trajectory(mechanism=mech, control_mm_deg=ctrl, knots_s=knots)


def scale_time(layout: Layout, X: np.ndarray, k: np.ndarray | float) -> np.ndarray:
    """Copies of decision vectors with every Δt multiplied by k (same path, k times slower).

    Scaling by k divides joint velocity by k, acceleration by k², jerk by k³; positions stay.
    """
    X = np.array(np.atleast_2d(X), dtype=float)
    X[:, layout.time_slice] *= np.asarray(k, dtype=float).reshape(-1, 1)
    return X
