"""Studies on Dask: resumable after a kill (no task runs twice), failed cells recorded while
the others finish, the report renders, --scheduler reaches an existing cluster."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from study_helpers import write_study

from dockctl.host.study.study_file import load_study
from dockctl.host.study.report import write_report
from dockctl.host.study.results import RESULTS_FILE, read_rows
from dockctl.host.study.runner import run_study


def _study_cmd(study: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "dockctl.host", "study", str(study), "--out", str(out),
            "--workers", "2", "--no-report", *extra]


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines(keepends=True) if path.exists() else []


@pytest.mark.timeout(240)
def test_killed_study_resumes_without_rerunning_a_task(tmp_path: Path) -> None:
    study = write_study(tmp_path / "s.yaml")
    out = tmp_path / "out"
    results = out / RESULTS_FILE
    proc = subprocess.Popen(_study_cmd(study, out), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 150
        while len(_lines(results)) < 2 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)  # the study and its worker processes at once
    finally:
        proc.wait(30)
    first = _lines(results)
    assert 2 <= len(first) < 8, f"expected a partial run, got {len(first)} rows"
    # a torn last line, as a crash mid-write would leave it, is dropped on resume
    with results.open("a") as f:
        f.write('{"task": "torn')
    again = subprocess.run(_study_cmd(study, out), capture_output=True, text=True, timeout=180)
    assert again.returncode == 0, again.stderr
    assert f"{len(first)} already recorded, {8 - len(first)} done, 0 failed" in again.stdout
    final = _lines(results)
    assert final[: len(first)] == first  # recorded rows untouched
    ids = [json.loads(line)["task"] for line in final]
    assert len(ids) == 8 and len(set(ids)) == 8  # every task once: none ran twice
    assert set(ids) == {c.task_id for c in load_study(study).cells()}
    third = subprocess.run(_study_cmd(study, out), capture_output=True, text=True, timeout=120)
    assert "8 already recorded, 0 done" in third.stdout and _lines(results) == final


@pytest.mark.timeout(240)
def test_failed_cell_recorded_others_finish_and_report_renders(tmp_path: Path) -> None:
    from distributed import LocalCluster

    # t_max 3 s is below the demo move's time-optimal bound (5.8 s): those cells fail
    study_path = write_study(tmp_path / "s.yaml", t_max_s="[3, 30]",
                             budgets="[{population: 8, iterations: 3}]")
    study = load_study(study_path)
    out = tmp_path / "out"
    # an existing cluster reached through its tcp:// address, the --scheduler path
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp://",
                      host="127.0.0.1", dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        run = run_study(study.cells(), out, scheduler=cluster.scheduler_address)
        assert (run.total, run.done, run.failed) == (8, 4, 4)
        # --retry-failed runs exactly the failed ones again (and they fail again)
        before = (out / RESULTS_FILE).read_text()
        again = run_study(study.cells(), out, scheduler=cluster.scheduler_address,
                          retry_failed=True)
    assert (again.skipped, again.done, again.failed) == (4, 0, 4)
    added = (out / RESULTS_FILE).read_text().removeprefix(before).splitlines()
    assert sorted(json.loads(line)["task"] for line in added) == sorted(
        json.loads(line)["task"] for line in before.splitlines()
        if json.loads(line)["status"] == "failed")
    rows = read_rows(out / RESULTS_FILE)
    failed = [r for r in rows if r["status"] == "failed"]
    assert {r["cell"]["t_max_s"] for r in failed} == {3.0}
    assert all("below the time-optimal bound" in r["error"] for r in failed)
    ok = [r for r in rows if r["status"] == "ok"]
    for r in ok:
        res = r["result"]
        assert res["selected"]["T_total_s"] <= 30.0 and res["selected"]["jerk_max"] <= 9.0
        assert set(res["extremes"]) == {"fastest", "smoothest", "easiest"}
        assert res["extremes"]["fastest"]["T_total_s"] == min(p[0] for p in res["pareto"])
        assert r["task_wall_s"] > 0 and 0 < r["task_cpu_s"] < 4 * r["task_wall_s"]
    report = write_report(study, out, command=f"dockctl study {study_path} --out {out}")
    text = report.read_text()
    for needle in ("Table 2", "Table 3", "Wilcoxon", "hypervolume", "Fig. 4", "Fig. 6",
                   "cannot be true: 86.6 mm/s³ is 9.6×", "Failed tasks", "4 plans ok, 4 plans failed",
                   f"dockctl study {study_path}", "dockctl plan --scenario"):
        assert needle in text, needle
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert figures == ["fig4-0-ruckig.png", "fig6-0.png", "hypervolume-0.png"]
    for name in figures:
        assert (out / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"figures/{name}" in text
