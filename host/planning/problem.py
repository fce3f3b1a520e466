"""The vectorised evaluator shared by every optimiser, and its pymoo Problem.

``Evaluator(mechanism, start, goal, options).evaluate(X) -> (F, G)`` for a whole population at
once: F (N, 3) = [T_total_s, jerk_max, n_act], G (N, 5) <= 0 feasible:

=====  =========================================================
G[:,0]  max_j max_t |q_j| / half_stroke_j - 1       (position)
G[:,1]  max_j max_t |q'_j| / max_velocity_j - 1     (velocity)
G[:,2]  max_j max_t |q''_j| / max_accel_j - 1       (acceleration)
G[:,3]  max_j max_t |q'''_j| / max_jerk_j - 1       (jerk)
G[:,4]  T_total / t_max - 1                         (time bound)
=====  =========================================================

The maxima are taken on a coarse grid (``samples_per_span`` equally spaced local parameters in
every knot span, ends included), which is what an optimiser needs; :mod:`constraints` verifies a
chosen trajectory on a grid of at most 1 ms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dockctl.host.errors import InputError
from dockctl.host.planning import bspline
from dockctl.host.planning.kinematics import check_move_reachable, joint_jets_packed
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.planning.objectives import Difficulty, jerk_max, n_act_jacobian, stroke_usage
from dockctl.host.planning.pose import Pose
from dockctl.host.planning.trajectory import (
    DEFAULT_N_FREE,
    Layout,
    Trajectory,
    control_points,
    decode,
)
from pymoo.core.problem import Problem
from threadpoolctl import ThreadpoolController

_THREADPOOLS = ThreadpoolController()
"""One BLAS thread inside the evaluator: its only matrix product is small, and idle OpenBLAS
threads spinning on a busy 2-core machine cost more than they save (median 10 ms -> 6 ms for a
population of 300)."""

N_CONSTRAINTS = 5
CONSTRAINT_NAMES = ("position", "velocity", "accel", "jerk", "t_max")


@dataclass(frozen=True)
class PlannerOptions:
    """Evaluator settings.

    Attributes:
        t_max_s: upper bound on the total time, s (paper §3.1: 450 s). Enforced as G[:,4].
        n_free: number of free control points (paper: 5).
        samples_per_span: coarse-grid samples per knot span, ends included (>= 3).
        difficulty: which third objective.
        dt_min_s: lower box bound of each Δt, s (paper's t_pre = 0.01 s).
    """

    t_max_s: float = 450.0
    n_free: int = DEFAULT_N_FREE
    samples_per_span: int = 8
    difficulty: Difficulty = Difficulty.STROKE_USAGE
    dt_min_s: float = 0.01

    def __post_init__(self) -> None:
        if not (np.isfinite(self.t_max_s) and self.t_max_s > 0):
            raise InputError(f"t_max must be a positive number of seconds, got {self.t_max_s}")
        if not (isinstance(self.samples_per_span, int) and self.samples_per_span >= 3):
            raise InputError(
                f"samples_per_span must be an integer >= 3, got {self.samples_per_span!r}"
            )
        if not (0 < self.dt_min_s < self.t_max_s):
            raise InputError(f"dt_min must be in (0, t_max), got {self.dt_min_s} s")
        if not isinstance(self.difficulty, Difficulty):
            raise InputError(f"difficulty must be a Difficulty, got {self.difficulty!r}")
        Layout(self.n_free)  # validates n_free


@dataclass(frozen=True)
class Evaluation:
    """Everything the evaluator computed for a population.

    Attributes:
        F: (N, 3) objectives [T_total_s, jerk_max mm/s³, n_act].
        G: (N, 5) constraints, <= 0 feasible (see module docstring).
        ratios: (N, 4) max over joints and grid of |q^(k)| / limit_k for k = 0..3 (so G[:, :4]
            = ratios - 1); feed to :func:`constraints.time_scale_factor`.
        joint_abs_max: (N, 4, 8) max |q_j^(k)| per order and joint, native units.
    """

    F: np.ndarray
    G: np.ndarray
    ratios: np.ndarray
    joint_abs_max: np.ndarray


class Evaluator:
    """Objectives and constraints of many decision vectors at once.

    Args:
        mechanism: the platform.
        start, goal: the scenario poses.
        options: evaluator settings.

    Raises:
        ReachError: the start or the goal pose is outside a stroke.
    """

    def __init__(
        self, mechanism: Mechanism, start: Pose, goal: Pose, options: PlannerOptions | None = None
    ) -> None:
        self.mechanism = mechanism
        self.options = options or PlannerOptions()
        self.layout = Layout(self.options.n_free)
        self.start = start.as_array()
        self.goal = goal.as_array()
        self.start_joints, self.goal_joints = check_move_reachable(mechanism, self.start, self.goal)
        self.limits = mechanism.limits_array()  # (4, 8)
        m = self.options.samples_per_span
        self._sigma = tuple(np.linspace(0.0, 1.0, m).tolist())
        trap = np.full(m, 1.0 / (m - 1))
        trap[[0, -1]] *= 0.5
        self._trap = trap
        self._inv_limits = 1.0 / self.limits

    @property
    def n_var(self) -> int:
        """Decision vector length."""
        return self.layout.n_var

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Box bounds (xl, xu) for the decision vector (see trajectory.Layout.bounds)."""
        return self.layout.bounds(self.options.t_max_s, self.options.dt_min_s)

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Objectives F (N, 3) and constraints G (N, 5) of decision vectors X (N, n_var)."""
        ev = self.evaluate_full(X)
        return ev.F, ev.G

    __call__ = evaluate

    def evaluate_full(self, X: np.ndarray) -> Evaluation:
        """Like :meth:`evaluate`, also returning the per-order maxima (for time scaling)."""
        with _THREADPOOLS.limit(limits=1, user_api="blas"):
            return self._evaluate_full(X)

    def _evaluate_full(self, X: np.ndarray) -> Evaluation:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.ndim != 2 or X.shape[1] != self.layout.n_var:
            raise InputError(f"X must have shape (N, {self.layout.n_var}), got {X.shape}")
        n = X.shape[0]
        dt = X[:, self.layout.time_slice]
        bad = ~np.all(np.isfinite(X), axis=1) | np.any(dt <= 0, axis=1)
        if np.any(bad):
            X = X.copy()
            X[bad] = 1.0  # any valid placeholder; these rows are overwritten below
            dt = X[:, self.layout.time_slice]
        ctrl = control_points(self.layout, self.start, self.goal, X)
        knots = bspline.clamped_knots(dt)
        coef, h = bspline.span_polynomials_fast(knots, ctrl)  # (6, 6, S, N), (S, N)
        pose = bspline.evaluate_on_span_grid_fast(coef, h, self._sigma)  # 4 x (6, m, S, N)
        q = joint_jets_packed(self.mechanism, pose)  # (4, 7, m, S, N)
        _, _, m, s, _ = q.shape
        q = q.reshape(4, 7, m * s, n)
        absq = np.abs(q, out=q)
        abs7 = absq.max(axis=2)  # (4, 7, N)
        abs_max = np.concatenate([abs7, abs7[:, 3:4]], axis=1).transpose(2, 0, 1)  # (N, 4, 8)
        ratios = (abs_max * self._inv_limits).max(axis=2)  # (N, 4)
        total = dt.sum(axis=1)
        w = (self._trap[:, None, None] * h).reshape(m * s, n) / total  # sums to 1 per individual
        if self.options.difficulty is Difficulty.STROKE_USAGE:
            f3 = stroke_usage(absq[0], self.limits[0, :7], w)  # J8 = J4
        else:
            f3 = n_act_jacobian(pose[0][4].reshape(m * s, n), w)
        F = np.stack([total, jerk_max(abs_max[:, 3], self.limits[3]), f3], axis=1)
        G = np.concatenate([ratios - 1.0, (total / self.options.t_max_s - 1.0)[:, None]], axis=1)
        if np.any(bad):
            F[bad] = np.inf
            G[bad] = 1e6
            ratios[bad] = np.inf
            abs_max[bad] = np.inf
        return Evaluation(F=F, G=G, ratios=ratios, joint_abs_max=abs_max)

    def decode(self, x: np.ndarray) -> Trajectory:
        """The Trajectory of one decision vector (see trajectory.decode)."""
        return decode(self.mechanism, self.layout, self.start, self.goal, x)


class TrajectoryProblem(Problem):
    """pymoo Problem around an Evaluator: n_obj = 3, n_ieq_constr = 5, vectorised."""

    def __init__(self, evaluator: Evaluator) -> None:
        xl, xu = evaluator.bounds()
        super().__init__(n_var=evaluator.n_var, n_obj=3, n_ieq_constr=N_CONSTRAINTS, xl=xl, xu=xu)
        self.evaluator = evaluator

    def _evaluate(self, x: np.ndarray, out: dict, *args, **kwargs) -> None:
        F, G = self.evaluator.evaluate(x)
        out["F"] = F
        out["G"] = G
