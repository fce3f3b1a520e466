"""Fixtures for the planner tests: the shipped mechanisms and scenarios."""

from __future__ import annotations

from pathlib import Path

import pytest

from dockctl.host.planning import load_mechanism, load_scenario

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"


@pytest.fixture(scope="session")
def mech():
    """The default platform (Table 4 strokes)."""
    return load_mechanism(CONFIGS / "mechanism.yaml")


@pytest.fixture(scope="session")
def paper_mech():
    """The paper's planner model (section 2.3.2 half-strokes, zero pose at the midpoint)."""
    return load_mechanism(CONFIGS / "mechanism-paper-model.yaml")


@pytest.fixture(scope="session")
def paper():
    return load_scenario(CONFIGS / "scenarios" / "paper.yaml")


@pytest.fixture(scope="session")
def demo():
    return load_scenario(CONFIGS / "scenarios" / "demo.yaml")
