"""One study cell: everything a plan needs, as plain values (it travels to Dask workers)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Cell:
    """One task of a study: a plan of one scenario on one mechanism with one setting.

    Attributes:
        scenario: the scenario file (absolute path).
        mechanism: the mechanism file, or "" for the scenario's own (else the default).
        algorithm, seed, population, iterations: the optimiser run.
        seeding: ``ruckig`` or ``none``; archive_size: 0 = unbounded.
        t_max_s: upper bound on the total time, s.
        select: the selection rule; weights: its weights (average rule).
    """

    scenario: str
    mechanism: str
    algorithm: str
    seed: int
    population: int
    iterations: int
    seeding: str
    archive_size: int
    t_max_s: float
    select: str
    weights: tuple[float, float, float]

    def as_dict(self) -> dict:
        """The cell as JSON-ready values."""
        d = asdict(self)
        d["weights"] = list(self.weights)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Cell:
        """Inverse of ``as_dict``."""
        return cls(**{**d, "weights": tuple(d["weights"])})

    @property
    def task_id(self) -> str:
        """A stable id: the hash of the cell's canonical JSON (same cell, same id)."""
        text = json.dumps(self.as_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def group(self) -> tuple:
        """Everything but the seed and the algorithm: cells compared with each other."""
        return (self.scenario, self.mechanism, self.population, self.iterations, self.seeding,
                self.archive_size, self.t_max_s)
