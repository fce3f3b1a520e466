"""Plain multi-objective salp swarm algorithm (MSSA, Mirjalili et al. 2017).

Symbols (Mirjalili et al., Adv. Eng. Softw. 114 (2017), eqs. 3.1–3.4, and the paper's eqs. 24,
25 and 28, which restate them):

- ``F``: the food source, one archive member per iteration, roulette wheel ∝ 1 / neighbour count.
- ``c1 = 2 exp(-(4 t / t_max)^2)`` (paper eq. 25), ``c2, c3 ~ U(0, 1)`` per dimension.
- leaders (the first N/2 salps): ``x_1j = F_j ± c1 ((ub_j - lb_j) c2 + lb_j)``, ``+`` if
  ``c3 >= 0.5`` (eq. 3.1). The swarm moves in the unit box (every variable scaled to [0, 1]),
  where ``lb = 0, ub = 1`` and the step is ``± c1 c2``; in raw coordinates the ``+ lb`` term would
  bias the step by the lower bound, an artefact of the original code we do not copy.
- followers: ``x_i = (x_i + x_{i-1}) / 2`` for i >= 2, sequentially, so follower i follows the
  already moved salp i - 1 (eq. 3.4 / paper eq. 28).
- positions are clipped to the box; every salp is evaluated; the archive keeps the feasible
  non-dominated points (bounded, crowded members removed by roulette).
"""

from __future__ import annotations

import numpy as np
from dockctl.host.optimise.base import Algorithm


def c1_coefficient(t: int, t_max: int) -> float:
    """``c1 = 2 exp(-(4 t / t_max)^2)`` (paper eq. 25, MSSA eq. 3.2)."""
    return 2.0 * float(np.exp(-((4.0 * t / t_max) ** 2)))


def follow_chain(U: np.ndarray, n_leaders: int) -> None:
    """Move the followers in place: ``x_i = (x_i + x_{i-1}) / 2`` for i >= n_leaders."""
    for i in range(n_leaders, U.shape[0]):
        U[i] = 0.5 * (U[i] + U[i - 1])


class SalpSwarm(Algorithm):
    """MSSA: leaders around one food source per iteration, followers in a chain."""

    name = "ssa"

    def _initialise(self, X: np.ndarray) -> None:
        self.evaluate(X)
        self.U = self.to_unit(X)
        self.n_leaders = self.population // 2

    def step(self, t: int, t_max: int) -> None:
        rng = self.rng
        food = self.to_unit(self.archive.select_food(rng)[0])
        c1 = c1_coefficient(t, t_max)
        n, d = self.n_leaders, self.problem.n_var
        c2 = rng.random((n, d))
        c3 = rng.random((n, d))
        step = c1 * c2
        U = self.U
        U[:n] = np.where(c3 >= 0.5, food + step, food - step)
        np.clip(U[:n], 0.0, 1.0, out=U[:n])
        follow_chain(U, n)
        self.evaluate(self.from_unit(U))
