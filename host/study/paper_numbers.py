"""The paper's published numbers that the report sets beside ours (Liu et al. 2024, §3.2–3.3).

Table 2 (single-objective optima of the fronts) and Table 3 (the average-optimal point), per
algorithm: (T_total s, |J|max mm/s³, N_act). The extracted text labels the rows A, B, C (LC-SSA)
and D, E, F (SSA) without saying which objective each row optimises; by their values A/D are the
smoothest (smallest jerk), B/E the easiest (smallest N_act) and C/F the fastest.
"""

from __future__ import annotations

JERK_LIMIT_MM_S3 = 9.0
"""The paper's own jerk limit (§2.3.2)."""

TABLE2 = {
    "lcssa": {"smoothest": (378.012, 0.756, 1.243), "easiest": (350.892, 1.300, 1.201),
              "fastest": (27.126, 86.600, 3.551)},
    "ssa": {"smoothest": (441.772, 0.678, 1.262), "easiest": (404.583, 1.226, 1.221),
            "fastest": (39.201, 85.708, 4.142)},
}
TABLE2_LABELS = {"lcssa": {"smoothest": "A", "easiest": "B", "fastest": "C"},
                 "ssa": {"smoothest": "D", "easiest": "E", "fastest": "F"}}
TABLE3 = {"lcssa": (30.479, 8.574, 1.200), "ssa": (47.231, 5.276, 1.272)}
PARETO_COUNTS = {"lcssa": 79, "ssa": 52}
TABLE3_IMPROVEMENT_PERCENT = 35.57
"""The paper's "improves the total time for attitude adjustment by 35.57 %" (LC-SSA vs SSA)."""
TABLE5_MEAN_S = 31.426
"""Table 5: "the average time consumed is 31.426 s" over its five experiments."""
TABLE5_TIMES_S = {1: 32.14, 2: 31.36, 3: 30.96, 4: 32.42, 5: 30.25}
"""Table 5: the adjustment time of each of the five experiments (their mean is 31.426 s)."""
BUDGET = {"population": 300, "iterations": 500}


def impossible(jerk_mm_s3: float) -> str:
    """A note for a published jerk above the paper's own limit, else ""."""
    if jerk_mm_s3 <= JERK_LIMIT_MM_S3:
        return ""
    return (f"cannot be true: {jerk_mm_s3:g} mm/s³ is {jerk_mm_s3 / JERK_LIMIT_MM_S3:.1f}× the "
            f"paper's own {JERK_LIMIT_MM_S3:g} mm/s³ limit")
