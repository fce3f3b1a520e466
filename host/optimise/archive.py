"""Bounded archive of feasible non-dominated solutions, shared by every optimiser.

Array-based on purpose: pymoo's ``Population``/``Individual`` bookkeeping costs about 6 ms per
generation of 300 here (measured), i.e. 3 s of a 500-iteration run, so the swarm keeps plain
numpy arrays and only the NSGA-II reference goes through pymoo's objects.

Constraint handling (Deb's constrained dominance): ``cv = sum(max(G, 0))``; a feasible point
(cv == 0) beats an infeasible one, two infeasible points compare by cv, two feasible points by
Pareto dominance. The archive holds feasible points only; until one is found the least-violating
point seen so far stands in as the food source.
"""

from __future__ import annotations

import numpy as np

#: Neighbourhood radius of the MSSA ranking, as a fraction of each objective's archive range
#: (Mirjalili et al. 2017, ``RankingProcess``: r = (max - min) / 20).
RANK_RADIUS_FRACTION = 1.0 / 20.0

UNBOUNDED = 0
"""``max_size`` of an archive that keeps every non-dominated point (the paper's Pareto counts,
79 against 52, need one: a bounded archive caps both)."""


def constraint_violation(G: np.ndarray) -> np.ndarray:
    """Total violation per row of ``G`` (``G <= 0`` is feasible); 0 for feasible rows."""
    if G.size == 0:
        return np.zeros(G.shape[0])
    return np.maximum(G, 0.0).sum(axis=1)


def dominates(Fa: np.ndarray, cva: np.ndarray, Fb: np.ndarray, cvb: np.ndarray) -> np.ndarray:
    """Elementwise constrained dominance of a over b for paired rows (bool array)."""
    fa, fb = cva <= 0.0, cvb <= 0.0
    pareto = np.all(Fa <= Fb, axis=1) & np.any(Fa < Fb, axis=1)
    return (fa & ~fb) | (~fa & ~fb & (cva < cvb)) | (fa & fb & pareto)


def compare_matrices(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(dom, eq)``: ``dom[i, j]`` when row ``A[i]`` Pareto-dominates ``B[j]`` (minimisation),
    ``eq[i, j]`` when they are equal.

    One 2-D comparison per objective: much faster than a 3-D broadcast reduced over a short
    last axis.
    """
    le = np.ones((A.shape[0], B.shape[0]), dtype=bool)
    lt = np.zeros_like(le)
    for k in range(A.shape[1]):
        a, b = A[:, k, None], B[None, :, k]
        le &= a <= b
        lt |= a < b
    return le & lt, le & ~lt


def dominance_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``M[i, j]`` is True when row ``A[i]`` Pareto-dominates row ``B[j]`` (minimisation)."""
    return compare_matrices(A, B)[0]


def non_dominated_mask(F: np.ndarray) -> np.ndarray:
    """True for rows of ``F`` that no other row dominates (minimisation)."""
    return ~dominance_matrix(F, F).any(axis=0)


def _first_unique(F: np.ndarray) -> np.ndarray:
    """Indices of the first occurrence of each distinct row of ``F``, in original order."""
    _, first = np.unique(F, axis=0, return_index=True)
    return np.sort(first)


KD_TREE_FROM = 1000
"""Members from which ``crowding_ranks`` counts neighbours with a k-d tree instead of the n × n
comparison (an unbounded archive reaches thousands of points; the dense way is O(n²) per food
choice). Bounded archives (<= 100 members + a batch) keep the dense, bit-for-bit path."""


def crowding_ranks(F: np.ndarray) -> np.ndarray:
    """MSSA neighbour count: members within ``RANK_RADIUS_FRACTION`` of the range on every axis.

    Each point counts itself, so every rank is at least 1.
    """
    span = F.max(axis=0) - F.min(axis=0)
    if F.shape[0] >= KD_TREE_FROM:
        return _crowding_ranks_tree(F, span)
    close = np.ones((F.shape[0], F.shape[0]), dtype=bool)
    for k in range(F.shape[1]):
        if span[k] > 0.0:
            close &= np.abs(F[:, k, None] - F[None, :, k]) < span[k] * RANK_RADIUS_FRACTION
    return close.sum(axis=1).astype(float)


def _crowding_ranks_tree(F: np.ndarray, span: np.ndarray) -> np.ndarray:
    """The same count with scipy's cKDTree (Chebyshev distance in span-normalised objectives;
    a constant objective is dropped). The radius is the largest float below the fraction, so
    ``<=`` in the tree is the dense test's ``<`` up to rounding of the normalisation."""
    from scipy.spatial import cKDTree

    live = span > 0.0
    if not live.any():
        return np.full(F.shape[0], float(F.shape[0]))
    U = (F[:, live] - F[:, live].min(axis=0)) / span[live]
    radius = np.nextafter(RANK_RADIUS_FRACTION, 0.0)
    counts = cKDTree(U).query_ball_point(U, radius, p=np.inf, return_length=True)
    return np.asarray(counts, dtype=float)


class Archive:
    """Store of feasible non-dominated points (``X``, ``F``, ``G``), bounded unless
    ``max_size`` is ``UNBOUNDED`` (0).

    When full, members are removed by roulette wheel with probability proportional to their
    neighbour count (MSSA), except the best member of each objective, which is never removed
    (so the extremes of the front, e.g. the minimum-time plan, cannot be lost by chance).
    """

    def __init__(self, max_size: int, n_var: int, n_obj: int, n_constr: int) -> None:
        if max_size != UNBOUNDED and max_size < max(n_obj, 1):
            raise ValueError(f"archive size must be 0 (unbounded) or >= n_obj = {n_obj}, "
                             f"got {max_size}")
        self.max_size = max_size
        self.X = np.empty((0, n_var))
        self.F = np.empty((0, n_obj))
        self.G = np.empty((0, n_constr))
        self.best_infeasible: tuple[np.ndarray, np.ndarray, float] | None = None

    def __len__(self) -> int:
        return self.X.shape[0]

    def update(self, X: np.ndarray, F: np.ndarray, G: np.ndarray, rng: np.random.Generator) -> None:
        """Merge a batch of evaluated points; keep the feasible non-dominated ones."""
        cv = constraint_violation(G)
        feasible = cv <= 0.0
        if not feasible.all():
            i = int(np.argmin(np.where(feasible, np.inf, cv)))
            if self.best_infeasible is None or cv[i] < self.best_infeasible[2]:
                self.best_infeasible = (X[i].copy(), F[i].copy(), float(cv[i]))
        if not feasible.any():
            return
        Xn, Fn, Gn = X[feasible], F[feasible], G[feasible]
        # newcomers dominated by a member (or equal to one) cannot enter
        if len(self):
            dom, eq = compare_matrices(self.F, Fn)
            beaten = dom.any(axis=0) | eq.any(axis=0)
            Xn, Fn, Gn = Xn[~beaten], Fn[~beaten], Gn[~beaten]
            if not len(Xn):
                return
        keep = _first_unique(Fn)
        Xn, Fn, Gn = Xn[keep], Fn[keep], Gn[keep]
        nd = non_dominated_mask(Fn)
        Xn, Fn, Gn = Xn[nd], Fn[nd], Gn[nd]
        stay = ~dominance_matrix(Fn, self.F).any(axis=0)
        X_all = np.concatenate([self.X[stay], Xn])
        F_all = np.concatenate([self.F[stay], Fn])
        G_all = np.concatenate([self.G[stay], Gn])
        excess = X_all.shape[0] - self.max_size
        if self.max_size != UNBOUNDED and excess > 0:
            ranks = crowding_ranks(F_all)
            # per objective, its minimum (ties: the smallest sum of objectives)
            total = F_all.sum(axis=1)
            at_min = F_all == F_all.min(axis=0)
            protected = np.unique(np.argmin(np.where(at_min, total[:, None], np.inf), axis=0))
            ranks[protected] = 0.0
            drop = rng.choice(X_all.shape[0], size=excess, replace=False, p=ranks / ranks.sum())
            kept = np.setdiff1d(np.arange(X_all.shape[0]), drop)
            X_all, F_all, G_all = X_all[kept], F_all[kept], G_all[kept]
        self.X, self.F, self.G = X_all, F_all, G_all

    def select_food(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float]:
        """The food source ``(x, f, cv)``: roulette wheel ∝ 1 / neighbour count (MSSA).

        Falls back to the least-violating point seen while no feasible point exists.
        """
        if len(self) == 0:
            if self.best_infeasible is None:
                raise RuntimeError("select_food before any evaluation")
            x, f, cv = self.best_infeasible
            return x.copy(), f.copy(), cv
        weights = 1.0 / crowding_ranks(self.F)
        i = rng.choice(len(self), p=weights / weights.sum())
        return self.X[i].copy(), self.F[i].copy(), 0.0
