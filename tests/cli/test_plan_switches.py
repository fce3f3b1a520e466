"""``dockctl plan`` switches: --seeding, --archive-size, --select and pareto.csv."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import dockctl.host.cli
from dockctl.host.cli import main
from dockctl.host.planning.pareto_csv import pareto_columns

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "configs" / "scenarios" / "demo.yaml"
SMALL = ["--population", "16", "--iterations", "6", "--t-max-s", "80", "--seed", "2"]


@pytest.fixture(autouse=True)
def _no_plugins(monkeypatch):
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [])


def _plan(out: Path, *extra: str) -> dict:
    assert main(["plan", "--scenario", str(DEMO), "--out", str(out), *SMALL, *extra]) == 0
    return json.loads((out / "plan.json").read_text())


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "pareto.csv").open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def average(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sw") / "avg"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(dockctl.host.cli, "entry_points", lambda group: [])
        _plan(out, "--select", "average")
    return out


def test_pareto_list_and_min_time_agree(average: Path) -> None:
    doc = json.loads((average / "plan.json").read_text())
    pareto = np.array(doc["pareto"])
    i = doc["min_time"]["index"]
    assert doc["pareto_verified"][i] and doc["pareto_verified"][doc["selected_index"]]
    assert pareto[i, 0] == doc["min_time"]["T_total_s"] == pareto[:, 0].min()
    assert list(pareto[doc["selected_index"]]) == [doc["objectives"][k]
                                                   for k in ("T_total_s", "jerk_max", "n_act")]


def test_pareto_csv_rows_match_plan_json(average: Path) -> None:
    doc = json.loads((average / "plan.json").read_text())
    rows = _rows(average)
    with (average / "pareto.csv").open() as f:
        header = f.readline().strip().split(",")
    assert header == pareto_columns(doc["n_free"])
    assert len(rows) == len(doc["pareto"])
    for r, p, v in zip(rows, doc["pareto"], doc["pareto_verified"]):
        assert [float(r[k]) for k in ("T_total_s", "jerk_max", "n_act")] == p
        assert r["verified"] == str(int(v))
        assert (r["time_scale"] != "") == v
    sel = rows[doc["selected_index"]]
    assert sel["selected"] == "1" and sum(r["selected"] == "1" for r in rows) == 1
    dv = doc["decision_vector"]
    n = doc["n_free"] + 1
    shape = [float(sel[f"s{i}_{c}"]) for i in range(n)
             for c in ("x", "y", "z", "yaw", "pitch", "roll")]
    times = [float(sel[f"dt{i}_s"]) for i in range(n)]
    assert shape == dv["shape_increments"] and times == dv["time_increments_s"]
    assert abs(sum(times) - doc["objectives"]["T_total_s"]) < 1e-6


def test_select_fastest_and_index(tmp_path: Path, average: Path) -> None:
    doc = _plan(tmp_path / "fast", "--select", "fastest")
    assert doc["select"] == "fastest"
    assert doc["selected_index"] == doc["min_time"]["index"]
    assert doc["objectives"]["T_total_s"] == min(p[0] for p in doc["pareto"])
    k = len(doc["pareto"]) - 1
    doc_k = _plan(tmp_path / "k", "--select", f"index:{k}")
    assert doc_k["selected_index"] == k and doc_k["pareto_verified"][k]
    smooth = _plan(tmp_path / "smooth", "--select", "smoothest")
    assert smooth["objectives"]["jerk_max"] == min(p[1] for p in smooth["pareto"])
    avg = json.loads((average / "plan.json").read_text())
    assert smooth["objectives"]["jerk_max"] < avg["min_time"]["jerk_max"]


def test_seeding_none_changes_the_front(tmp_path: Path, average: Path) -> None:
    doc = _plan(tmp_path / "none", "--seeding", "none")
    seeded = json.loads((average / "plan.json").read_text())
    assert doc["seeding"] is False and seeded["seeding"] is True
    assert doc["n_eval"] < seeded["n_eval"]  # the seeding's evaluations are counted
    # seeds set the fast end: without them the fastest point is slower at this budget
    assert doc["min_time"]["T_total_s"] > seeded["min_time"]["T_total_s"]


def test_archive_size_recorded(tmp_path: Path) -> None:
    doc = _plan(tmp_path / "a5", "--archive-size", "5", "--select", "average")
    assert doc["archive_size"] == 5 and len(doc["pareto"]) <= 5
    doc0 = _plan(tmp_path / "a0", "--archive-size", "0", "--select", "average")
    assert doc0["archive_size"] == 0 and len(doc0["pareto"]) >= len(doc["pareto"])
