"""What one study task does on a worker: plan one cell and summarise it as a JSON-ready row.

Runs inside a Dask worker process with one BLAS thread (threadpoolctl): the evaluator's numpy
work is small-matrix, and one process per core with several BLAS threads each would
oversubscribe the cores (docs/study.md). The planner itself needs no change to run here.
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

import numpy as np
from dockctl.host.study.cell import Cell

POSE_CURVE_SAMPLES = 101
"""Samples of the selected trajectory kept per row for the pose-space figure (Fig. 6)."""


def _point(result, index: int) -> dict:
    p = result.verified[index]
    return {"index": index, "T_total_s": p.T_total_s, "jerk_max": p.jerk_max,
            "n_act": p.n_act, "time_scale": p.time_scale}


def plan_cell(cell: Cell):
    """Plan one cell (in this process); returns the ``PlanResult``."""
    from dockctl.host.planning.mechanism import load_mechanism
    from dockctl.host.planning.plan import plan
    from dockctl.host.planning.problem import PlannerOptions
    from dockctl.host.planning.scenario import load_scenario

    sc = load_scenario(cell.scenario)
    mech = load_mechanism(cell.mechanism or sc.mechanism_path)  # None: the default
    return plan(sc.start_pose, sc.goal_pose, mech, cell.algorithm, cell.population,
                cell.iterations, cell.seed, options=PlannerOptions(t_max_s=cell.t_max_s),
                weights=cell.weights, seeding=cell.seeding == "ruckig",
                archive_size=cell.archive_size, select=cell.select, verify_extremes=True)


def summarise(result) -> dict:
    """The row's ``result``: objectives of the selected point and the three single-objective
    optima (all verified), the reported Pareto set, and the selected pose curve."""
    traj = result.trajectory
    t = np.linspace(0.0, traj.duration_s, POSE_CURVE_SAMPLES)
    poses = traj.pose_jets(t)[0]
    return {
        "bound_T_s": result.bound.T_bound_s,
        "selected": _point(result, result.selected_index),
        "extremes": {k: _point(result, i) for k, i in result.extremes.items()},
        "pareto": result.pareto_objectives.tolist(),
        "pareto_verified": result.pareto_verified.tolist(),
        "pareto_size": int(len(result.pareto_F)),
        "n_eval": result.n_eval,
        "optimise_wall_s": result.optimise_wall_s,
        "pose_curve": {"t_s": t.tolist(), "poses_mm_deg": poses.tolist()},
    }


def run_cell(cell_dict: dict) -> dict:
    """The Dask task: plan one cell with one BLAS thread; returns the row's ``result`` part
    plus where and how long it ran (wall and the worker process's CPU seconds). Exceptions propagate (the runner records them)."""
    from threadpoolctl import threadpool_limits

    cell = Cell.from_dict(cell_dict)
    start, cpu = time.perf_counter(), os.times()
    with threadpool_limits(limits=1):
        result = plan_cell(cell)
        summary = summarise(result)
    end = os.times()
    return {"result": summary, "task_wall_s": time.perf_counter() - start,
            # the worker process's CPU over the task (its other threads' too: a few %)
            "task_cpu_s": (end.user - cpu.user) + (end.system - cpu.system),
            "worker": f"{socket.gethostname()}:{os.getpid()}",
            "scenario_name": Path(cell.scenario).stem}
