"""Offline planner core: mechanism, kinematics, B-spline trajectory model, evaluator.

Usage (for the optimisers, the plan pipeline and the executor)::

    from dockctl.host.planning import (
        load_mechanism, load_scenario, Pose, Evaluator, PlannerOptions, TrajectoryProblem,
        verify, fit_to_limits, time_scale_factor, scale_time,
    )
    mech = load_mechanism("configs/mechanism-paper-model.yaml")   # ConfigError on bad input
    sc = load_scenario("configs/scenarios/paper.yaml")             # sc.start_pose, sc.goal_pose
    ev = Evaluator(mech, sc.start_pose, sc.goal_pose, PlannerOptions(t_max_s=450.0, n_free=5))
                                                # ReachError if start/goal is outside a stroke
    xl, xu = ev.bounds()                        # box bounds, arrays (ev.n_var,)
    F, G = ev.evaluate(X)                       # X (N, n_var) -> F (N, 3), G (N, 5); G <= 0 ok
    full = ev.evaluate_full(X)                  # + full.ratios (N, 4) for time scaling
    k = time_scale_factor(full.ratios)          # (N,) smallest k >= 1 (inf: stroke broken)
    X_ok = scale_time(ev.layout, X, k)          # Δt * k: v/k, a/k², jerk/k³
    traj = ev.decode(X_ok[0])                   # Trajectory: duration_s, joint_jets(t_s)
    traj, report, k = fit_to_limits(traj)       # fine-grid (<= 1 ms) verified, exact
    report.raise_if_violated()                  # ReachError (stroke) / PlanningError, one line
    problem = TrajectoryProblem(ev)             # pymoo Problem (vectorised)

Decision vector (``ev.layout``, default n_free = 5 -> n_var = 42)::

    x[0 : 6*(n_free+1)]          shape increments s, row-major (increment i, coordinate
                                 x,y,z,yaw,pitch,roll), each in [1e-3, 1]; free control point i per
                                 coordinate = start + (s_0+..+s_i)/(s_0+..+s_{n_free})·(goal-start)
    x[6*(n_free+1) : 7*(n_free+1)]  time increments Δt_0..Δt_{n_free}, s, in [dt_min, t_max];
                                 T_total = ΣΔt (constrained <= t_max by G[:, 4])

F columns: T_total_s (s), jerk_max (mm/s³; J4/J8 scaled by jerk-limit ratio), n_act (default
stroke usage in [0, 1]; ``Difficulty.N_ACT_JACOBIAN`` for the paper-style 1/cos(pitch) index).
G columns: position, velocity, accel, jerk (max ratio to limit - 1) and T_total/t_max - 1.
"""

from dockctl.host.planning.constraints import (
    LimitCheck,
    Verification,
    fit_to_limits,
    scaled,
    time_scale_factor,
    verify,
)
from dockctl.host.planning.kinematics import (
    check_move_reachable,
    check_reachable,
    condition_number,
    forward,
    inverse,
    inverse_jets,
    jacobian,
    travel_mm_deg,
)
from dockctl.host.planning.mechanism import (
    JOINT_NAMES,
    JOINT_UNITS,
    Axis,
    JointSpec,
    Mechanism,
    load_mechanism,
)
from dockctl.host.planning.objectives import OBJECTIVE_NAMES, Difficulty
from dockctl.host.planning.pose import POSE_FIELDS, Pose
from dockctl.host.planning.problem import (
    CONSTRAINT_NAMES,
    Evaluation,
    Evaluator,
    PlannerOptions,
    TrajectoryProblem,
)
from dockctl.host.planning.scenario import Scenario, load_scenario
from dockctl.host.planning.trajectory import Layout, Trajectory, decode, scale_time

__all__ = [
    "CONSTRAINT_NAMES",
    "JOINT_NAMES",
    "JOINT_UNITS",
    "OBJECTIVE_NAMES",
    "POSE_FIELDS",
    "Axis",
    "Difficulty",
    "Evaluation",
    "Evaluator",
    "JointSpec",
    "Layout",
    "LimitCheck",
    "Mechanism",
    "PlannerOptions",
    "Pose",
    "Scenario",
    "Trajectory",
    "TrajectoryProblem",
    "Verification",
    "check_move_reachable",
    "check_reachable",
    "condition_number",
    "decode",
    "fit_to_limits",
    "forward",
    "inverse",
    "inverse_jets",
    "jacobian",
    "load_mechanism",
    "load_scenario",
    "scale_time",
    "scaled",
    "time_scale_factor",
    "travel_mm_deg",
    "verify",
]
