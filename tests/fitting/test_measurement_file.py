"""Measurement files: the format parses strictly; every bad or hostile file is one line, exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import dockctl.host.cli
from dockctl.host.cli import main
from dockctl.host.fitting import Insertion, load_measurement

from fitting_helpers import DEMO_MEASUREMENT, START, measure_file

DEMO_TEXT = DEMO_MEASUREMENT.read_text()


@pytest.fixture(autouse=True)
def _no_plugins(monkeypatch):
    """Only host's own verbs."""
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [])


def _edit(old: str, new: str, count: int = 1):
    def make(tmp: Path) -> Path:
        assert old in DEMO_TEXT
        f = tmp / "bad.yaml"
        f.write_text(DEMO_TEXT.replace(old, new, count))
        return f
    return make


def _raw(content: bytes | str):
    def make(tmp: Path) -> Path:
        f = tmp / "bad.yaml"
        f.write_bytes(content if isinstance(content, bytes) else content.encode())
        return f
    return make


def _csv(body: str):
    def make(tmp: Path) -> Path:
        (tmp / "moving.csv").write_text(body)
        start = DEMO_TEXT.index("moving:")
        end = DEMO_TEXT.index("docking:")
        f = tmp / "bad.yaml"
        f.write_text(DEMO_TEXT[:start] + "moving:\n  points: moving.csv\n" + DEMO_TEXT[end:])
        return f
    return make


HEADER = "name,nominal_x_mm,nominal_y_mm,nominal_z_mm,measured_x_mm,measured_y_mm,measured_z_mm\n"

# case -> (file maker, words the one line must contain)
CASES = {
    "unknown top key": (_edit("docking:", "dokcing: {}\ndocking:"), "bad.yaml:"),
    "unknown point key": (_edit("  - name: S1\n", "  - name: S1\n    colour: red\n"),
                          "moving.points[0].colour: unknown key"),
    "NaN coordinate": (_edit("nominal_mm: [-1300.0,", "nominal_mm: [.nan,"),
                       "nominal_mm: .nan is not a finite number"),
    "infinite standoff": (_edit("standoff_mm: 20.0", "standoff_mm: .inf"), "standoff_mm"),
    "negative standoff": (_edit("standoff_mm: 20.0", "standoff_mm: -5"), "below the minimum"),
    "two-number point": (_edit("nominal_mm: [-1300.0, 186.1955, 107.5]",
                               "nominal_mm: [-1300.0, 186.1955]"),
                         "nominal_mm: expected 3 numbers, got a list of 2"),
    "text coordinate": (_edit("nominal_mm: [-1300.0,", "nominal_mm: [abc,"),
                        "expected a number, got 'abc'"),
    "points not a list": (_edit("  points:\n  - name: S1", "  points: 7\n  - name: S1"),
                          "bad.yaml"),
    "six-number pose": (_edit("contact_pose: [2600.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
                              "contact_pose: [2600.0, 0.0]"), "contact_pose: expected 6"),
    "wrong format": (_edit("format: dockctl.measurement/1", "format: other/2"),
                     "format: expected 'dockctl.measurement/1'"),
    "bad insertion": (_edit("insertion: -x", "insertion: z"), "insertion"),
    "duplicate key": (_edit("standoff_mm: 20.0,", "standoff_mm: 20.0, standoff_mm: 2,"),
                      "duplicate key 'standoff_mm'"),
    "duplicate point": (_edit("name: S2", "name: S1"), "duplicate point name 'S1'"),
    "pose and references": (_edit("  reference_points:", "  pose: [0, 0, 0, 0, 0, 0]\n"
                                  "  reference_points:"), "give exactly one of pose"),
    "zero accuracy": (_edit("fixed_um: 15.0, per_m_um: 6.0", "fixed_um: 0, per_m_um: 0"),
                      "accuracy of zero"),
    "binary file": (_raw(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe"), "bad.yaml:1: not a UTF-8 text file"),
    "control characters": (_raw("format: \x00\x01\x02"), "malformed YAML"),
    "5000-deep nesting": (_raw("a: " + "[" * 5000 + "]" * 5000), "bad.yaml:1: nested more "
                          "than 32 levels deep"),
    "5000-deep mapping": (_raw("a:\n" + "".join(" " * i + "b:\n" for i in range(1, 5000))),
                          "more than 4000000: a measurement file is far smaller"),
    "300-deep mapping": (_raw("a:\n" + "".join(" " * i + "b:\n" for i in range(1, 300))),
                         "bad.yaml:202: indented more than 200 columns"),
    "deep mapping, narrow": (_raw("a:\n" + "".join(" " * (i % 150) + "- b:\n"
                                                   for i in range(1, 3000))), "bad.yaml"),
    "huge file": (_raw("# " + "x" * 4_000_000), "4000002 bytes, more than 4000000"),
    "endless file": (lambda t: Path("/dev/zero"), "/dev/zero: is a character device, not a"),
    "400-digit integer": (_edit("standoff_mm: 20.0", "standoff_mm: " + "9" * 400),
                          "standoff_mm: 999"),
    "400-digit coordinate": (_edit("nominal_mm: [-1300.0,", "nominal_mm: [" + "7" * 400 + ","),
                             "is out of range"),
    "5000-digit integer": (_edit("standoff_mm: 20.0", "standoff_mm: " + "9" * 5000),
                           "more digits than can be read"),
    "empty file": (_raw(""), "the file is empty"),
    "top-level list": (_raw("- 1\n- 2\n"), "expected a mapping at the top level"),
    "unclosed bracket": (_raw("format: [1, 2\ninstrument: {"), "malformed YAML"),
    "missing file": (lambda t: t / "nope.yaml", "no such file"),
    "csv bad header": (_csv("name,x,y,z\n"), "moving.csv:1: header must be"),
    "csv NaN": (_csv(HEADER + "S1,nan,0,0,1,2,3\n"), "moving.csv:2: 'S1': must be a finite"),
    "csv short row": (_csv(HEADER + "S1,0,0,0,1,2\n"), "moving.csv:2: expected 7 fields"),
    "csv empty name": (_csv(HEADER + ",0,0,0,1,2,3\n"), "moving.csv:2: expected a name"),
    "csv missing": (lambda t: _without_csv(t), "moving.csv: no such file"),
    "csv binary": (lambda t: _binary_csv(t), "moving.csv:1: not a UTF-8 text file"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_file_one_line_exit_2(case: str, tmp_path: Path, capsys) -> None:
    make, words = CASES[case]
    path = make(tmp_path)
    code = main(["fit", str(path), "--trials", "2"])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("dockctl fit: ") and words in err, err
    assert out == ""


def _binary_csv(tmp: Path) -> Path:
    path = _csv("")(tmp)
    (tmp / "moving.csv").write_bytes(b"\xff\xfe\x00binary")
    return path


def _without_csv(tmp: Path) -> Path:
    path = _csv("")(tmp)
    (tmp / "moving.csv").unlink()
    return path


@pytest.mark.parametrize("args, words", [
    (["--encoder-pose", "1,2,3"], "--encoder-pose: expected 6"),
    (["--encoder-pose", "1,2,3,4,5,nan"], "must be finite"),
    (["--trials", "x"], "--trials: expected an integer"),
    (["--trials", "1"], "--trials: must be >= 2"),
    (["--residual-tolerance-mm", "-1"], "--residual-tolerance-mm"),
    (["--mechanism", "/nonexistent.yaml"], "no such file"),
])
def test_bad_options_one_line_exit_2(args, words, capsys) -> None:
    assert main(["fit", str(DEMO_MEASUREMENT), *args]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and words in err, err


def test_csv_points_read_like_yaml_points(tmp_path: Path) -> None:
    m = load_measurement(DEMO_MEASUREMENT)
    rows = [f"{p.name},{','.join(map(str, p.nominal_mm))},"
            + (",,," if p.measured_mm is None else ",".join(map(str, p.measured_mm)))
            for p in m.moving_points]
    rows[2] = "S3," + ",".join(map(str, m.moving_points[2].nominal_mm)) + ",,,"
    path = _csv(HEADER + "\n".join(rows) + "\n")(tmp_path)
    got = load_measurement(path)
    assert got.moving_points[0] == m.moving_points[0]
    assert got.moving_points[2].measured_mm is None
    assert got.mating_points == m.mating_points and got.insertion is Insertion.MINUS_X


def test_fit_prints_poses_residuals_and_sigma(capsys) -> None:
    assert main(["fit", str(DEMO_MEASUREMENT), "--trials", "20"]) == 0
    out = capsys.readouterr().out
    for words in ("current pose  [500.2", "goal pose     [455.4", "± [", "standoff 20 mm",
                  "moving    residuals RMS", "20 trials, seed ", "from the file's content",
                  "detectability (alpha 0.1%, power 80%)", "ref R1 "):
        assert words in out


def test_fit_json_with_encoder_pose(capsys) -> None:
    enc = ",".join(str(v) for v in START)
    assert main(["fit", str(DEMO_MEASUREMENT), "--json", "--trials", "20",
                 "--encoder-pose", enc]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["encoder_pose"]["x_mm"] == START[0]
    assert doc["encoder_difference_mm"] < 0.1
    assert set(doc) >= {"current_pose", "goal_pose", "contact_pose", "goal_sigma", "moving"}


def test_fit_refusal_from_the_cli(tmp_path: Path, capsys) -> None:
    from dataclasses import replace

    from fitting_helpers import EXACT
    path = measure_file(tmp_path, replace(EXACT, bumped=("S4", (1.0, 0.0, 0.0))))
    assert main(["fit", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("dockctl fit: moving point S4 is 1.000 mm off"), err
