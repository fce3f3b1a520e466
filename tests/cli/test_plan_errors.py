"""Every bad input of ``dockctl plan``: exit 2, one line on stderr, nothing written."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import dockctl.host.cli
from dockctl.host.cli import main
from dockctl.host.errors import InputError
from dockctl.host.planning import output
from dockctl.host.planning.output import load_plan

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "configs" / "scenarios" / "demo.yaml"
PAPER = ROOT / "configs" / "scenarios" / "paper.yaml"
GOOD = "500.19,158.33,1220,1.5,1.15,2.3"
GOAL = "455.40,128.25,1210,0.31,2.0,7.9"
SMALL = ["--population", "8", "--iterations", "2", "--t-max-s", "60"]


@pytest.fixture(autouse=True)
def _no_plugins(monkeypatch):
    """Only host's own verbs: these tests must not depend on other packages' plugins."""
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [])


def _bad_yaml(tmp: Path) -> list[str]:
    f = tmp / "bad.yaml"
    f.write_text("start_pose: [1, 2\ngoal_pose: {")
    return ["--scenario", str(f)]


def _unknown_key(tmp: Path) -> list[str]:
    f = tmp / "typo.yaml"
    f.write_text(DEMO.read_text().replace("mechanism: ../mechanism.yaml", "mechansim: x"))
    return ["--scenario", str(f)]


CASES = {
    "unparseable pose": lambda t: ["--start", "1,2,3", "--goal", GOAL],
    "not a number": lambda t: ["--start", "1,2,x,4,5,6", "--goal", GOAL],
    "NaN": lambda t: ["--start", GOOD.replace("1220", "nan"), "--goal", GOAL],
    "unknown algorithm": lambda t: ["--scenario", str(DEMO), "--algorithm", "pso"],
    "unreachable pose": lambda t: ["--scenario", str(PAPER)],
    "malformed YAML": _bad_yaml,
    "unknown scenario key": _unknown_key,
    "missing scenario": lambda t: ["--scenario", str(t / "nope.yaml")],
    "missing mechanism": lambda t: ["--scenario", str(DEMO), "--mechanism", str(t / "m.yaml")],
    "bad population": lambda t: ["--scenario", str(DEMO), "--population", "many"],
    "zero iterations": lambda t: ["--scenario", str(DEMO), "--iterations", "0"],
    "bad period": lambda t: ["--scenario", str(DEMO), "--period-s", "-1"],
    "bad weights": lambda t: ["--scenario", str(DEMO), "--weights", "1,1"],
    "zero weights": lambda t: ["--scenario", str(DEMO), "--weights", "0,0,0"],
    "both inputs": lambda t: ["--scenario", str(DEMO), "--start", GOOD, "--goal", GOAL],
    "no goal": lambda t: ["--start", GOOD],
    "no motion": lambda t: ["--start", GOOD, "--goal", GOOD],
    "t_max below the bound": lambda t: ["--scenario", str(DEMO), "--t-max-s", "3"],
    "population 1e9": lambda t: ["--scenario", str(DEMO), "--population", "1e9"],
    "population above the bound": lambda t: ["--scenario", str(DEMO), "--population",
                                             "1000000000"],
    "budget product above the bound": lambda t: ["--scenario", str(DEMO), "--population",
                                                 "100000", "--iterations", "100000"],
    "period 1e-7": lambda t: ["--scenario", str(DEMO), "--period-s", "1e-7"],
    "t_max 1e9": lambda t: ["--scenario", str(DEMO), "--t-max-s", "1e9"],
    "seed above 2**32": lambda t: ["--scenario", str(DEMO), "--seed", str(2**33)],
    "unknown seeding": lambda t: ["--scenario", str(DEMO), "--seeding", "random"],
    "unknown select": lambda t: ["--scenario", str(DEMO), "--select", "best"],
    "negative select index": lambda t: ["--scenario", str(DEMO), "--select", "index:-1"],
    "select index past the set": lambda t: ["--scenario", str(DEMO), "--select", "index:5000"],
    "archive smaller than the objectives": lambda t: ["--scenario", str(DEMO),
                                                      "--archive-size", "2"],
    "archive above the bound": lambda t: ["--scenario", str(DEMO), "--archive-size", "1e6"],
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_exit_2_one_line_nothing_written(case: str, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    args = ["plan", *SMALL, *CASES[case](tmp_path), "--out", str(out)]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("dockctl plan: ")
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_unreachable_names_the_joint(tmp_path: Path, capsys) -> None:
    main(["plan", "--scenario", str(PAPER), "--out", str(tmp_path / "o")])
    assert "J6 would need" in capsys.readouterr().err


def test_console_script_exit_code(tmp_path: Path) -> None:
    script = ("import sys, dockctl.host.cli as c; c.entry_points = lambda group: []; "
              "sys.exit(c.main(sys.argv[1:]))")
    proc = subprocess.run(
        [sys.executable, "-c", script, "plan", "--scenario", str(DEMO), "--algorithm", "pso",
         "--out", str(tmp_path / "o")], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "dockctl plan: --algorithm: unknown 'pso' (known: lcssa, ssa, nsga2)"]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("exc, code", [(KeyboardInterrupt, 130), (OSError, 2)])
def test_interrupted_write_leaves_nothing(tmp_path: Path, monkeypatch, capsys, exc, code) -> None:
    def boom(*args, **kwargs):
        raise exc("stop")

    monkeypatch.setattr(output, "joints_figure", boom)
    out = tmp_path / "o"
    assert main(["plan", "--scenario", str(DEMO), "--out", str(out), *SMALL]) == code
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_failed_rewrite_keeps_the_old_plan(tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "o"
    assert main(["plan", "--scenario", str(DEMO), "--out", str(out), *SMALL]) == 0
    before = (out / "plan.json").read_bytes()
    monkeypatch.setattr(output, "pareto_figure", lambda *a: (_ for _ in ()).throw(OSError("x")))
    code = main(["plan", "--scenario", str(DEMO), "--out", str(out), "--seed", "9", *SMALL])
    assert code == 2
    assert (out / "plan.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_refuses_to_replace_a_directory_with_other_files(tmp_path: Path, capsys) -> None:
    precious = tmp_path / "home"
    precious.mkdir()
    (precious / "notes.txt").write_text("keep me")
    assert main(["plan", "--scenario", str(DEMO), "--out", str(precious), *SMALL]) == 2
    assert "holds other files (notes.txt)" in capsys.readouterr().err
    assert sorted(p.name for p in precious.iterdir()) == ["notes.txt"]
    a_file = tmp_path / "f"
    a_file.write_text("x")
    assert main(["plan", "--scenario", str(DEMO), "--out", str(a_file), *SMALL]) == 2
    assert a_file.read_text() == "x"


def _plan_dir(tmp_path: Path) -> Path:
    out = tmp_path / "p"
    assert main(["plan", "--scenario", str(DEMO), "--out", str(out), *SMALL]) == 0
    return out


def test_load_plan_is_strict(tmp_path: Path) -> None:
    d = _plan_dir(tmp_path)
    load_plan(d)
    csv = (d / "profile.csv").read_text()
    doc = (d / "plan.json").read_text()
    breakages = {
        "not found": lambda: (d / "profile.csv").unlink(),
        "not valid JSON": lambda: (d / "plan.json").write_text(doc[:-40]),
        "missing key": lambda: (d / "plan.json").write_text(
            json.dumps({k: v for k, v in json.loads(doc).items() if k != "knots_s"})),
        "header must be": lambda: (d / "profile.csv").write_text("t," + csv.split(",", 1)[1]),
        "non-numeric": lambda: (d / "profile.csv").write_text(csv.replace("0.", "x.", 3)),
        "is not T_total": lambda: (d / "profile.csv").write_text(
            "\n".join(csv.splitlines()[:-1]) + "\n"),
    }
    for message, breakage in breakages.items():
        breakage()
        with pytest.raises(InputError, match=message) as info:
            load_plan(d)
        assert "\n" not in str(info.value)
        (d / "profile.csv").write_text(csv)
        (d / "plan.json").write_text(doc)
    with pytest.raises(InputError, match="not found"):
        load_plan(tmp_path / "nothing")
