"""Dock tasks of a study: embedded docks on a LocalCluster, their rows and recordings, the
Table 5 section and Fig. 10, resuming without re-running a dock, a refused experiment recorded
and not fatal, one dock at a time per host, a cluster with no realtime worker refused."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from study_helpers import ROOT, SCENARIOS

from dockctl.host.errors import ConfigError, InputError
from dockctl.host.study.study_file import load_study
from dockctl.host.study.results import RESULTS_FILE, read_rows
from dockctl.host.study.runner import run_study

CONFIGS = ROOT / "configs"
# a short move near the paper-model zero pose (paper frame): a dock task in ~20 s
TINY = """name: tiny dock
frame: paper
start_pose: [478.795, 143.29, 1215.0, 1.11, 3.625, 5.1]
goal_pose: [479.795, 144.29, 1215.5, 1.21, 3.625, 5.2]
"""
def _write(tmp: Path, repeats: int = 2) -> Path:
    (tmp / "tiny.yaml").write_text(TINY)
    # the shipped paper-model drives, powered up next to their home switches: homing is short
    drives = (CONFIGS / "studies" / "virtual-drives-paper-model.yaml").read_text()
    drives = re.sub(r"initial_position_(mm|deg): [-0-9.]+", r"initial_position_\1: 0.2", drives)
    (tmp / "drives.yaml").write_text(drives)
    study = tmp / "docks.yaml"
    study.write_text(f"""name: docks
scenarios: [{SCENARIOS / 'demo.yaml'}]
algorithms: [lcssa]
seeds: 0-0
budgets: [{{population: 8, iterations: 2}}]
t_max_s: [60]
docks:
  experiments: [tiny.yaml, {SCENARIOS / 'table5-1.yaml'}]
  mechanisms: [{CONFIGS / 'mechanism-paper-model.yaml'}]
  drive_config: drives.yaml
  repeats: {repeats}
  population: 8
  iterations: 2
  t_max_s: 30
  select: fastest
""")
    return study


def _study(study: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dockctl.host", "study", str(study), "--out",
                           str(out), "--workers", "2", *extra], capture_output=True, text=True,
                          timeout=400, check=False)


def _check_dock_row(row: dict, out: Path) -> None:
    res = row["result"]
    assert row["worker"] and row["task_wall_s"] > res["total_time_s"]
    # the 10 ms stream of the planned trajectory: its duration to the slot
    assert abs(res["total_time_s"] - res["planned_time_s"]) <= 0.011
    assert 1.0 < res["total_time_s"] < 30.0
    follow = res["max_following_error"]
    assert set(follow) == {"J1_mm", "J2_mm", "J3_mm", "J4_deg", "J5_mm", "J6_mm", "J7_mm",
                           "J8_deg"}
    # inside the monitors' trip limits (configs/machine.yaml), and something was measured
    assert all(0.0 < follow[k] < (0.2 if k.endswith("deg") else 1.0) for k in follow)
    err = res["final_pose_error"]
    assert all(abs(err[k]) <= 0.05 for k in ("x_mm", "y_mm", "z_mm"))
    assert all(abs(err[k]) <= 0.01 for k in ("yaw_deg", "pitch_deg", "roll_deg"))
    rec = Path(res["recording"])
    assert rec.parent == out / "recordings" and rec.name == f"{row['task']}.mcap"
    assert rec.read_bytes()[:8] == b"\x89MCAP0\r\n"


def _docks(out: Path) -> tuple[list[dict], list[dict]]:
    rows = [r for r in read_rows(out / RESULTS_FILE) if r["cell"].get("kind") == "dock"]
    return ([r for r in rows if r["status"] == "ok"],
            [r for r in rows if r["status"] == "refused"])


@pytest.mark.timeout(420)
def test_docks_run_report_and_resume_without_rerunning(tmp_path: Path) -> None:
    study = _write(tmp_path, repeats=2)
    out = tmp_path / "out"
    first = _study(study, out)
    assert first.returncode == 0, first.stderr
    assert "5 tasks: 0 already recorded, 3 done, 0 failed, 2 refused" in first.stdout
    ok, refused = _docks(out)
    assert len(ok) == 2 and len(refused) == 2
    for r in ok:
        _check_dock_row(r, out)
        assert Path(r["cell"]["scenario"]).name == "tiny.yaml"
    assert sorted((r["cell"]["repeat"], r["cell"]["seed"]) for r in ok) == [(0, 0), (1, 1)]
    # two workers, yet one dock at a time on this host
    a, b = sorted(ok, key=lambda r: r["dock_started_unix_s"])
    assert a["dock_started_unix_s"] + a["task_wall_s"] <= b["dock_started_unix_s"] + 0.01
    # the refused experiment names its joint (docs/kinematics.md, Table 5) and nothing ran
    for r in refused:
        assert "table5-1.yaml is unreachable" in r["error"] and "J7" in r["error"]
        assert not (out / "recordings" / f"{r['task']}.mcap").exists()
    text = (out / "report.md").read_text()
    for needle in ("## Table 5: docks on the virtual axes", "31.426", "32.14 s", "refused",
                   "| 2 / 2 |", "dockctl dock --scenario", "### Fig. 10", "Table 2"):
        assert needle in text, needle
    fig10 = sorted((out / "figures").glob("fig10-*.png"))
    assert [p.name.rsplit("-", 1)[-1] for p in fig10] == ["tiny.png"]
    assert fig10[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"figures/{fig10[0].name}" in text
    recorded = (out / RESULTS_FILE).read_text()
    stamps = {r["task"]: Path(r["result"]["recording"]).stat().st_mtime_ns for r in ok}

    # one more repeat: only the new tasks run; the recorded docks are not docked again
    again = _study(study, out, "--repeats", "3")
    assert again.returncode == 0, again.stderr
    assert "7 tasks: 5 already recorded, 1 done, 0 failed, 1 refused" in again.stdout
    assert (out / RESULTS_FILE).read_text().startswith(recorded)
    assert all(Path(r["result"]["recording"]).stat().st_mtime_ns == stamps[r["task"]]
               for r in ok)
    ids = [json.loads(line)["task"] for line in (out / RESULTS_FILE).read_text().splitlines()]
    assert len(ids) == len(set(ids)) == 7
    ok3, _ = _docks(out)
    (new,) = [r for r in ok3 if r["task"] not in stamps]
    assert (new["cell"]["repeat"], new["cell"]["seed"]) == (2, 2)
    _check_dock_row(new, out)
    assert "| 3 / 3 |" in (out / "report.md").read_text()


def test_cluster_without_realtime_workers_refused_before_any_task(tmp_path: Path) -> None:
    from distributed import LocalCluster

    study = load_study(_write(tmp_path))
    out = tmp_path / "out"
    with (LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                       host="127.0.0.1", dashboard_address=None) as cluster,
          pytest.raises(InputError, match="no worker offers the 'realtime' resource")):
        run_study(study.dock_cells(), out, scheduler=cluster.scheduler_address)
    assert read_rows(out / RESULTS_FILE) == []


def test_docks_only_study_and_bad_docks_sections(tmp_path: Path) -> None:
    study = load_study(CONFIGS / "studies" / "table5.yaml")
    # every experiment docked with the default rule and with the paper's average rule
    assert study.cells() == [] and len(study.dock_cells()) == 2 * 25
    assert {c.select for c in study.dock_cells()} == {"margins", "average"}
    reach = {Path(c.scenario).stem for c in study.dock_cells()}
    assert reach == {f"table5-{n}" for n in range(1, 6)}
    bad = tmp_path / "bad.yaml"
    exp = SCENARIOS / "table5-2.yaml"
    for docks, message in (
            ("{experiments: [], repeats: 1}", "empty list: no dock experiments"),
            (f"{{experiments: [{exp}], repeats: 0}}", "below the minimum"),
            (f"{{experiments: [{exp}], repeats: 1, select: smoothest}}",
             "expected one of margins, average, fastest"),
            (f"{{experiments: [{exp}], repeats: 1, machine: nowhere.yaml}}", "not found")):
        bad.write_text(f"docks: {docks}\n")
        with pytest.raises(ConfigError, match=message):
            load_study(bad)
    # through the CLI: one line, exit 2, nothing written
    bad.write_text(f"docks: {{experiments: [{exp}], repeats: 1, speed: 2}}\n")
    proc = subprocess.run([sys.executable, "-m", "dockctl.host", "study", str(bad), "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, timeout=60,
                          check=False)
    assert proc.returncode == 2, proc.stderr
    assert "docks.speed: unknown key" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not (tmp_path / "o").exists()
