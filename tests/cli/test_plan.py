"""``dockctl plan`` end to end with a small budget: outputs, limits in the CSV, loader."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import dockctl.host.cli
from dockctl.host.cli import main
from dockctl.host.planning.mechanism import load_mechanism
from dockctl.host.planning.output import PROFILE_HEADER, REQUIRED_KEYS, load_plan

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "configs" / "scenarios" / "demo.yaml"
SMALL = ["--population", "16", "--iterations", "6", "--t-max-s", "80"]


@pytest.fixture(autouse=True)
def _no_plugins(monkeypatch):
    """Only host's own verbs: these tests must not depend on other packages' plugins."""
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [])


@pytest.fixture(scope="module")
def planned(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plan") / "demo"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(dockctl.host.cli, "entry_points", lambda group: [])
        code = main(["plan", "--scenario", str(DEMO), "--out", str(out), "--seed", "3", *SMALL])
    assert code == 0
    return out


def test_outputs_written(planned: Path) -> None:
    names = sorted(p.name for p in planned.iterdir())
    assert names == ["joints.png", "pareto.csv", "pareto.png", "plan.json", "profile.csv"]
    assert not [p for p in planned.parent.iterdir() if p.name.startswith(".")]  # no temp dirs
    for png in ("joints.png", "pareto.png"):
        assert (planned / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_profile_rows_and_last_time(planned: Path) -> None:
    doc = json.loads((planned / "plan.json").read_text())
    lines = (planned / "profile.csv").read_text().splitlines()
    assert lines[0] == PROFILE_HEADER
    data = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    t = data[:, 0]
    T = doc["objectives"]["T_total_s"]
    assert t[0] == 0.0 and abs(t[-1] - T) < 1e-9
    np.testing.assert_allclose(np.diff(t[:-1]), 0.01, atol=1e-9)
    assert 0 < t[-1] - t[-2] <= 0.01 + 1e-9
    assert len(t) == int(np.floor(T / 0.01 + 1e-9)) + 1 + (T % 0.01 > 1e-9)
    assert all(len(v.split(".")[1]) >= 9 for v in lines[1].split(","))
    assert doc["profile"]["rows"] == len(t)


def test_limits_hold_in_the_csv_by_finite_differences(planned: Path) -> None:
    doc = json.loads((planned / "plan.json").read_text())
    mech = load_mechanism(ROOT / "configs" / "mechanism.yaml")
    limits = mech.limits_array()
    data = np.loadtxt(planned / "profile.csv", delimiter=",", skiprows=1)
    q = data[:-1, 1:]  # the uniform part of the grid
    h = 0.01
    # divided differences equal a derivative somewhere in between (mean value theorem)
    diffs = [np.abs(q), np.abs(np.diff(q, 1, axis=0)) / h, np.abs(np.diff(q, 2, axis=0)) / h**2,
             np.abs(np.diff(q, 3, axis=0)) / h**3]
    for k, d in enumerate(diffs):
        assert np.all(d.max(axis=0) <= limits[k] * (1 + 1e-9) + 1e-5), (k, d.max(axis=0))
    assert doc["objectives"]["jerk_max"] <= 9.0


def test_plan_json_keys(planned: Path) -> None:
    doc = json.loads((planned / "plan.json").read_text())
    for key in REQUIRED_KEYS:
        assert key in doc
    assert set(doc["objectives"]) == {"T_total_s", "jerk_max", "n_act"}
    assert set(doc["start_pose"]) == {"x_mm", "y_mm", "z_mm", "yaw_deg", "pitch_deg", "roll_deg"}
    assert list(doc["start_joints"]) == PROFILE_HEADER.split(",")[1:]
    assert doc["algorithm"] == "lcssa" and doc["seed"] == 3 and doc["population"] == 16
    assert doc["iterations"] == 6 and doc["t_max_s"] == 80.0
    assert all(len(p) == 3 for p in doc["pareto"]) and doc["pareto"]
    assert doc["bound_T_s"] > 0 and doc["ratio"] >= 1.0
    assert doc["objectives"]["T_total_s"] == pytest.approx(doc["knots_s"][-1])
    assert doc["objectives"]["T_total_s"] == pytest.approx(
        sum(doc["decision_vector"]["time_increments_s"]))
    assert len(doc["control_points_mm_deg"]) == 11
    assert doc["limits"]["J1"]["max_jerk_mm_s3"] == 9.0
    assert all(c["worst_abs"] <= c["limit"] for c in doc["verification"]["checks"])
    assert doc["verification"]["period_s"] <= 0.001


def test_load_plan_round_trip(planned: Path) -> None:
    loaded = load_plan(planned)
    assert loaded.joints.shape == (loaded.times_s.size, 8)
    assert loaded.times_s[-1] == pytest.approx(loaded.duration_s, abs=1e-9)
    np.testing.assert_allclose(loaded.joints[0], list(loaded.document["start_joints"].values()),
                               atol=1e-9)
    np.testing.assert_allclose(loaded.joints[-1], list(loaded.document["goal_joints"].values()),
                               atol=1e-9)


def test_same_seed_same_plan(planned: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    assert main(["plan", "--scenario", str(DEMO), "--out", str(again), "--seed", "3", *SMALL]) == 0
    a = json.loads((planned / "plan.json").read_text())
    b = json.loads((again / "plan.json").read_text())
    a.pop("optimise_wall_s"), b.pop("optimise_wall_s")
    assert a == b
    assert (planned / "profile.csv").read_bytes() == (again / "profile.csv").read_bytes()


def test_json_summary_and_start_goal(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sg"
    code = main(["plan", "--start", "500.19,158.33,1220,1.5,1.15,2.3",
                 "--goal", "455.40,128.25,1210,0.31,2.0,7.9", "--out", str(out), "--json",
                 "--algorithm", "nsga2", "--weights", "1,0,0", "--select", "average", *SMALL])
    assert code == 0
    info = json.loads(capsys.readouterr().out)
    assert info["algorithm"] == "nsga2" and info["t_max_s"] == 80.0
    assert info["weights"] == [1.0, 0.0, 0.0]
    doc = json.loads((out / "plan.json").read_text())
    assert doc["selection_weights"] == [1.0, 0.0, 0.0]
    # weight on time only: the selected point is the fastest of the set
    assert doc["pareto"][doc["selected_index"]][0] == min(p[0] for p in doc["pareto"])
    assert info["objectives"]["T_total_s"] >= info["bound_T_s"]
    assert (out / "profile.csv").is_file()
