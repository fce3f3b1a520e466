"""LC-SSA: the salp swarm with Lévy-flight leaders and Cauchy mutation of the food source
(Liu et al., Symmetry 2024, 16, 1028, section 2.3.3).

Symbols and equations (the paper's numbering; its extracted text lost minus signs, see
docs/planner.md "Optimisers" for every reading taken):

- ``x_b`` / ``F``: the food source (global best). Multi-objective: one archive member per
  iteration, roulette wheel ∝ 1 / neighbour count, exactly as in MSSA.
- Lévy step, Mantegna's algorithm (eqs. 21–23): ``s = u / |v|^(1/beta)``, ``beta = 1.5``,
  ``u ~ N(0, sigma_u^2)``, ``v ~ N(0, 1)``,
  ``sigma_u = [Gamma(1+beta) sin(pi beta/2) / (Gamma((1+beta)/2) beta 2^((beta-1)/2))]^(1/beta)``.
  The extraction shows ``|v|^beta-1`` and ``Gamma(1+beta/2)``; Mantegna's exponent is 1/beta and
  his denominator Gamma((1+beta)/2), which we use.
- Leader update with Lévy flight (eq. 24): ``x_1j = F_j ± c1 ((ub_j - lb_j) levy_j + lb_j)``,
  ``+`` if ``c3 >= 0.5``; in the unit box that the swarm moves in, ``F_j ± c1 levy_j``.
- ``c1 = 2 exp(-(4 t / t_max)^2)`` (eq. 25).
- Cauchy mutation of the food source (eq. 27): ``x_1j = x_bj + eta_j x_bj`` with
  ``eta = tan((xi - 0.5) pi)``, ``xi ~ U(0, 1)`` per dimension, in the problem's own (raw)
  coordinates, so the perturbation is relative to each variable's value as written.
- Selection probability (eq. 28, read as): ``P_t = exp(-20 t / t_max) + theta``, ``theta =
  0.05``; a leader uses the Lévy update if ``s < P_t`` (``s ~ U(0, 1)`` per leader), otherwise the
  Cauchy mutation. Every literal reading of the extracted formula is >= 1.05 or < 0 for all t
  (no switching at all); this is the literal ``exp(1 - t/t_max)^20`` divided by its value at
  t = 0, which starts at 1 + theta (all Lévy) and decays to theta (Cauchy late in the run, as
  the text says).
- Greedy rule (eq. 29), multi-objective reading: a leader's candidate replaces the leader only if
  the food source does not constrained-dominate it; otherwise the leader keeps its previous
  position. A candidate that dominates the food source replaces it in the archive (the archive
  update does that), which is the paper's ``X_b(t) = x_1`` branch.
- Followers (eq. 30): ``x_i = (x_i + x_{i-1}) / 2``, sequential, after the leaders' greedy step.

One iteration evaluates N/2 leader candidates, then N/2 followers: N evaluations, like MSSA;
both batches are merged into the archive once, at the end of the iteration (the archive is only
read when the next food source is chosen).
"""

from __future__ import annotations

import math

import numpy as np
from dockctl.host.optimise.archive import constraint_violation, dominates
from dockctl.host.optimise.base import Algorithm
from dockctl.host.optimise.ssa import c1_coefficient, follow_chain

LEVY_BETA = 1.5
THETA = 0.05


def mantegna_sigma_u(beta: float) -> float:
    """Mantegna's sigma_u for a Lévy-stable step of index ``beta`` (paper eq. 23)."""
    num = math.gamma(1.0 + beta) * math.sin(math.pi * beta / 2.0)
    den = math.gamma((1.0 + beta) / 2.0) * beta * 2.0 ** ((beta - 1.0) / 2.0)
    return (num / den) ** (1.0 / beta)


def levy_steps(rng: np.random.Generator, shape: tuple[int, ...], beta: float = LEVY_BETA
               ) -> np.ndarray:
    """Lévy-flight steps ``s = u / |v|^(1/beta)`` (paper eq. 22, Mantegna)."""
    u = rng.standard_normal(shape) * mantegna_sigma_u(beta)
    v = rng.standard_normal(shape)
    return u / np.abs(v) ** (1.0 / beta)


def selection_probability(t: int, t_max: int, theta: float = THETA) -> float:
    """``P_t = exp(-20 t / t_max) + theta`` (our reading of paper eq. 28)."""
    return float(np.exp(-20.0 * t / t_max)) + theta


class LevyCauchySalpSwarm(Algorithm):
    """LC-SSA (paper section 2.3.3) on the shared archive."""

    name = "lcssa"

    def _initialise(self, X: np.ndarray) -> None:
        F, G = self.evaluate(X)
        self.U = self.to_unit(X)
        self.F = F
        self.cv = constraint_violation(G)
        self.n_leaders = self.population // 2

    def step(self, t: int, t_max: int) -> None:
        rng = self.rng
        n, d = self.n_leaders, self.problem.n_var
        food_x, food_f, food_cv = self.archive.select_food(rng)
        food_u = self.to_unit(food_x)
        c1 = c1_coefficient(t, t_max)
        use_levy = rng.random(n) < selection_probability(t, t_max)
        c3 = rng.random((n, d))
        levy = c1 * levy_steps(rng, (n, d))
        cand_levy = np.where(c3 >= 0.5, food_u + levy, food_u - levy)
        eta = np.tan((rng.random((n, d)) - 0.5) * np.pi)
        cand_cauchy = self.to_unit(food_x + eta * food_x)
        cand = np.clip(np.where(use_levy[:, None], cand_levy, cand_cauchy), 0.0, 1.0)

        X_c = self.from_unit(cand)
        F_c, G_c = self.evaluate(X_c, update_archive=False)
        cv_c = constraint_violation(G_c)
        worse = dominates(np.broadcast_to(food_f, F_c.shape), np.full(n, food_cv), F_c, cv_c)
        accept = ~worse
        U = self.U
        U[:n][accept] = cand[accept]
        self.F[:n][accept] = F_c[accept]
        self.cv[:n][accept] = cv_c[accept]

        follow_chain(U, n)
        X_f = self.from_unit(U[n:])
        F_f, G_f = self.evaluate(X_f, update_archive=False)
        self.F[n:] = F_f
        self.cv[n:] = constraint_violation(G_f)
        # one archive merge per iteration (the archive is read only at the next food choice)
        self.archive.update(np.concatenate([X_c, X_f]), np.concatenate([F_c, F_f]),
                            np.concatenate([G_c, G_f]), rng)
