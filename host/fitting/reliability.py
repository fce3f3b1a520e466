"""Detectability of a bumped target: Baarda's internal and external reliability of the fit.

For every measured coordinate j (instrument frame) of a group's rigid fit, the redundancy
number ``r_j`` is the diagonal of ``R = I - A (AᵀPA)⁻¹ AᵀP`` (A: the fit's 3n x 6 design
matrix ``[I, -[q_i]x]`` at the measured points q_i, P: the weights 1/σ²). A bias of that
coordinate is found by the one-dimensional test of its standardised residual at significance
α with power β when it is at least the minimal detectable bias

    MDB_j = δ0 · σ_j / sqrt(r_j),   δ0 = z(1 - α/2) + z(β)

(Baarda 1968; z from ``scipy.stats.norm``; α 0.1 %, β 80 % give δ0 = 4.13). A target's MDB is
the largest of its three coordinates'. Its external reliability here is how far a bump of that
size, left undetected, moves the docking goal: the whole chain re-solved with the coordinate
biased, the largest translation (mm) and rotation (deg) change over the three coordinates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

ALPHA = 0.001
"""Significance level of the test each MDB refers to (0.1 %, two-sided)."""
POWER = 0.80
"""Probability that a bias of the MDB is detected (80 %)."""


def delta0(alpha: float = ALPHA, power: float = POWER) -> float:
    """Baarda's non-centrality bound sqrt(λ0) for a one-dimensional test."""
    from scipy import stats  # here: importing scipy.stats costs ~0.3 s of every CLI start

    return float(stats.norm.ppf(1.0 - alpha / 2.0) + stats.norm.ppf(power))


@dataclass(frozen=True)
class Detectability:
    """How large a bump of one target the fit would have detected, and what it would do.

    Attributes:
        group, name: the target.
        redundancy: the smallest redundancy number of its three coordinates (0..1).
        mdb_mm: the minimal detectable bias, mm (the largest of its coordinates').
        goal_shift_mm, goal_shift_deg: how far an undetected bump of the MDB moves the goal
            pose (largest over the three coordinates).
        exceeds_tolerance: that shift is larger than the docking tolerance.
    """

    group: str
    name: str
    redundancy: float
    mdb_mm: float
    goal_shift_mm: float
    goal_shift_deg: float
    exceeds_tolerance: bool

    def to_json(self) -> dict:
        """The target's reliability as a JSON-ready dict."""
        return {"group": self.group, "name": self.name, "redundancy": self.redundancy,
                "mdb_mm": self.mdb_mm if np.isfinite(self.mdb_mm) else None, "goal_shift_mm": self.goal_shift_mm,
                "goal_shift_deg": self.goal_shift_deg,
                "exceeds_tolerance": self.exceeds_tolerance}


def redundancy_numbers(points_mm: np.ndarray, sigma_mm: np.ndarray) -> np.ndarray:
    """Redundancy numbers (N, 3) of a rigid fit's coordinates at points (N, 3), σ (N,)."""
    n = len(points_mm)
    q = points_mm - points_mm.mean(axis=0)
    a = np.zeros((3 * n, 6))
    for i, (x, y, z) in enumerate(q):
        a[3 * i:3 * i + 3, :3] = np.eye(3)
        a[3 * i:3 * i + 3, 3:] = -np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    w = np.repeat(1.0 / sigma_mm**2, 3)
    normal = a.T @ (a * w[:, None])
    hat = a @ np.linalg.solve(normal, a.T * w[None, :])
    return np.clip(1.0 - np.diag(hat), 0.0, 1.0).reshape(n, 3)


def detectability(group: str, names: tuple[str, ...], measured_mm: np.ndarray,
                  sigma_mm: np.ndarray, goal_shift: Callable[[int, int, float], np.ndarray],
                  tolerance: tuple[float, float]) -> list[Detectability]:
    """The reliability of every target of one group.

    Args:
        group, names: the group and its usable targets.
        measured_mm: their instrument coordinates (N, 3); sigma_mm: their σ (N,).
        goal_shift: (point, coordinate, bias mm) -> the goal's pose change [dx.. mm, deg].
        tolerance: the docking tolerance (mm, deg).
    """
    r = redundancy_numbers(measured_mm, sigma_mm)
    d0 = delta0()
    out = []
    for i, name in enumerate(names):
        with np.errstate(divide="ignore"):
            mdb = np.where(r[i] > 1e-9, d0 * sigma_mm[i] / np.sqrt(r[i]), np.inf)
        shift_mm = shift_deg = 0.0
        for j in range(3):
            if np.isfinite(mdb[j]):
                d = goal_shift(i, j, float(mdb[j]))
                shift_mm = max(shift_mm, float(np.linalg.norm(d[:3])))
                shift_deg = max(shift_deg, float(np.max(np.abs(d[3:]))))
        worst = float(np.max(mdb))
        exceeds = (not np.isfinite(worst) or shift_mm > tolerance[0]
                   or shift_deg > tolerance[1])
        out.append(Detectability(group, name, float(np.min(r[i])), worst, shift_mm,
                                 shift_deg, bool(exceeds)))
    return out
