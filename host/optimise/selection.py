"""Selection of the "average optimal" point of a Pareto set (paper section 3.1, eq. 31).

``min_x sum_i c_i (f_i(x) - f_i,min) / (f_i,max - f_i,min)`` over the set, with ``f_i,min`` and
``f_i,max`` the extremes of objective i *within the set* and ``c_i`` the weights (paper: all 1).
Because the normalisation uses the set's own extent, anything that stretches the front (for
example the upper time bound t_max, which lets the low-jerk end reach far out in time) moves the
selected point: report t_max with every selection.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

DEFAULT_WEIGHTS = (1.0, 1.0, 1.0)


def normalised_scores(F: np.ndarray, weights: Sequence[float] = DEFAULT_WEIGHTS) -> np.ndarray:
    """The weighted min–max normalised sum of every row of ``F`` (n, n_obj).

    An objective that is constant over the set contributes 0.

    Raises:
        ValueError: empty set, weights of the wrong length, or a negative/non-finite weight.
    """
    F = np.asarray(F, dtype=float)
    w = np.asarray(weights, dtype=float)
    if F.ndim != 2 or F.shape[0] == 0:
        raise ValueError("cannot select from an empty Pareto set")
    if w.shape != (F.shape[1],):
        raise ValueError(f"need {F.shape[1]} weights, got {w.shape[0] if w.ndim else 0}")
    if not np.all(np.isfinite(w)) or np.any(w < 0.0):
        raise ValueError(f"weights must be finite and >= 0, got {tuple(w)}")
    lo, hi = F.min(axis=0), F.max(axis=0)
    span = hi - lo
    norm = np.where(span > 0.0, (F - lo) / np.where(span > 0.0, span, 1.0), 0.0)
    return norm @ w


def average_optimal_index(F: np.ndarray, weights: Sequence[float] = DEFAULT_WEIGHTS) -> int:
    """Index of the row of ``F`` with the smallest normalised weighted sum (first on ties)."""
    return int(np.argmin(normalised_scores(F, weights)))


SELECT_RULES = ("margins", "average", "fastest", "smoothest", "easiest")
"""Named rules of ``select``: the fastest shape timed to the margins of every limit (margins,
``host/planning/pace.py``: it needs the limits, so it is not a score over objectives), the
average optimum (eq. 31) or the single-objective optimum of T_total (fastest), jerk_max
(smoothest) or n_act (easiest); ``index:K`` names a row."""

_OBJECTIVE_OF_RULE = {"fastest": 0, "smoothest": 1, "easiest": 2}


def parse_select(text: str) -> str | int:
    """``average|fastest|smoothest|easiest`` -> the name, ``index:K`` -> K (int >= 0).

    Raises:
        ValueError: anything else (the message lists what is accepted).
    """
    if text in SELECT_RULES:
        return text
    if text.startswith("index:"):
        try:
            k = int(text[len("index:"):])
        except ValueError:
            k = -1
        if k >= 0:
            return k
    raise ValueError(f"select {text!r}: expected one of {', '.join(SELECT_RULES)} or index:K "
                     "with K >= 0")


def rule_scores(F: np.ndarray, rule: str, weights: Sequence[float] = DEFAULT_WEIGHTS
                ) -> np.ndarray:
    """The score that ``rule`` minimises over the rows of ``F`` (ties: the first row)."""
    if rule == "average":
        return normalised_scores(F, weights)
    try:
        return np.asarray(F, dtype=float)[:, _OBJECTIVE_OF_RULE[rule]]
    except KeyError:
        if rule == "margins":
            raise ValueError("the margins rule times shapes against the limits: "
                             "host/planning/pace.py, not a score of the objectives") from None
        raise ValueError(f"unknown selection rule {rule!r}") from None
