"""``pareto.csv``: every archived Pareto point with its objectives, whether it was verified on
the 1 ms grid, and its decision vector.

Columns: ``index``, ``verified`` (1/0), ``selected`` (1/0), ``T_total_s``, ``jerk_max``,
``n_act`` (the values reported in plan.json's ``pareto``: verified and time-stretched where
``verified`` is 1, the optimiser's coarse-grid values otherwise), ``time_scale`` (the stretch k
of a verified row, empty otherwise), then the decision vector: ``s{i}_{coord}`` shape increments
(i = 0..n_free, coord the pose axes x, y, z, yaw, pitch, roll) and ``dt{i}_s`` time increments (stretched by
``time_scale`` where verified, so every row's vector gives that row's objectives).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import TYPE_CHECKING

from dockctl.protocol.joints import POSE_AXES

if TYPE_CHECKING:
    from dockctl.host.planning.plan import PlanResult

PARETO_CSV_FILE = "pareto.csv"
_COORDS = POSE_AXES


def pareto_columns(n_free: int) -> list[str]:
    """The header of pareto.csv for ``n_free`` free control points."""
    shape = [f"s{i}_{c}" for i in range(n_free + 1) for c in _COORDS]
    times = [f"dt{i}_s" for i in range(n_free + 1)]
    return ["index", "verified", "selected", "T_total_s", "jerk_max", "n_act", "time_scale",
            *shape, *times]


def write_pareto_csv(result: PlanResult, path: Path) -> None:
    """Write pareto.csv for ``result`` (one row per archived point, in archive order)."""
    F = result.pareto_objectives
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(pareto_columns(result.options.n_free))
        for i in range(len(F)):
            point = result.verified.get(i)
            x = point.x if point is not None else result.pareto_X[i]
            w.writerow([i, int(point is not None), int(i == result.selected_index),
                        *(repr(float(v)) for v in F[i]),
                        repr(point.time_scale) if point is not None else "",
                        *(repr(float(v)) for v in x)])
