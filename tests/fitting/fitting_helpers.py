"""Helpers of the fitting tests: the virtual tracker's cell written to a temporary file."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from dockctl.host.fitting import FitOptions, FitResult, fit_measurement, load_measurement
from dockctl.host.planning import load_mechanism, load_scenario
from dockctl.virtual_axes.tracker import TrackerConfig, write_measurement

ROOT = Path(__file__).resolve().parents[2]
DEMO_MEASUREMENT = ROOT / "configs" / "measurements" / "demo.yaml"
DEMO_SCENARIO = load_scenario(ROOT / "configs" / "scenarios" / "demo.yaml")
START = tuple(DEMO_SCENARIO.start_pose.as_array())
GOAL = tuple(DEMO_SCENARIO.goal_pose.as_array())
MECHANISM = load_mechanism()

EXACT = replace(TrackerConfig(), noise_um=0.0, noise_per_m_um=0.0)
"""The demo cell without noise (the stated accuracy stays 15 µm + 6 µm/m)."""

FIXED_15UM = replace(TrackerConfig(), noise_um=15.0, noise_per_m_um=0.0, stated_fixed_um=15.0,
                     stated_per_m_um=0.0, write_reference_points=False)
"""8 points per segment at 15 µm per coordinate, instrument frame given as a transform."""


def measure_file(tmp: Path, config: TrackerConfig = EXACT, pose=START, seed: int = 0,
                 name: str = "m.yaml") -> Path:
    """Write the tracker's measurement of ``pose`` into ``tmp/name``."""
    return write_measurement(config, tuple(pose), tmp / name, seed)


def fit_file(path: Path, trials: int = 0, **kwargs) -> FitResult:
    """Load and fit with the default mechanism."""
    return fit_measurement(load_measurement(path), MECHANISM, FitOptions(trials=trials),
                           **kwargs)
