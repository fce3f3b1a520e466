"""Helpers for the study tests: tiny study files on the demo scenario."""

from __future__ import annotations

from pathlib import Path


ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "configs" / "scenarios"


def write_study(path: Path, **overrides: str) -> Path:
    """A 2 x 2 x 2 study at a tiny budget (algorithms x seeds x t_max), keys overridable."""
    keys = {
        "name": "tiny",
        "scenarios": f"[{SCENARIOS / 'demo.yaml'}]",
        "algorithms": "[lcssa, ssa]",
        "seeds": "0-1",
        "budgets": "[{population: 12, iterations: 4}]",
        "t_max_s": "[60, 80]",
    }
    keys.update(overrides)
    path.write_text("".join(f"{k}: {v}\n" for k, v in keys.items() if v is not None))
    return path
