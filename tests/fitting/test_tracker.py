"""The virtual tracker: its CLI, its configuration, and the shipped demo measurement."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dockctl.host.fitting import FitError, load_measurement
from dockctl.virtual_axes.errors import ConfigError
from dockctl.virtual_axes.tracker import TrackerConfig, main, measure
from dockctl.virtual_axes.tracker_config import config_from_dict, load_tracker_config

from fitting_helpers import DEMO_MEASUREMENT, EXACT, ROOT, START, fit_file

DEMO_POSE = "500.19,158.33,1220,1.5,1.15,2.3"


def test_demo_measurement_is_what_the_tracker_writes(tmp_path: Path) -> None:
    """configs/measurements/demo.yaml is the tracker's output for the command in its header."""
    header = DEMO_MEASUREMENT.read_text().splitlines()[0]
    assert header.endswith(f"--true-pose {DEMO_POSE} --seed 1")
    out = tmp_path / "demo.yaml"
    assert main(["--true-pose", DEMO_POSE, "--seed", "1", "--out", str(out)]) == 0
    assert out.read_text() == DEMO_MEASUREMENT.read_text()


def test_python_dash_m_and_seed(tmp_path: Path) -> None:
    runs = []
    for name, seed in (("a.yaml", "5"), ("b.yaml", "5"), ("c.yaml", "6")):
        proc = subprocess.run(
            [sys.executable, "-m", "dockctl.virtual_axes.tracker", "--true-pose", DEMO_POSE,
             "--out", str(tmp_path / name), "--seed", seed],
            capture_output=True, text=True, timeout=60, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
        runs.append((tmp_path / name).read_text().split("\n", 1)[1])
    assert runs[0] == runs[1] != runs[2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.yaml", "b.yaml", "c.yaml"]


def test_noise_scale_and_bump_reach_the_coordinates() -> None:
    def moving(config: TrackerConfig, seed: int = 0) -> np.ndarray:
        doc = measure(config, START, seed)
        return np.array([p["measured_mm"] for p in doc["moving"]["points"]])

    exact = moving(EXACT)
    noisy = moving(replace(EXACT, noise_um=15.0)) - exact
    assert 0.008 < noisy.std() < 0.025  # 15 µm per coordinate, 24 samples
    scaled = moving(replace(EXACT, scale_error_ppm=(100.0, 0.0, 0.0))) / exact
    np.testing.assert_allclose(scaled[:, 0], 1.0001, atol=1e-7)  # coordinates kept to 0.1 µm
    np.testing.assert_allclose(scaled[:, 1:], 1.0, atol=1e-7)
    bumped = moving(replace(EXACT, bumped=("S2", (0.0, 0.0, 0.5))))
    moved = np.linalg.norm(bumped - exact, axis=1)
    assert moved[1] == pytest.approx(0.5, abs=1e-3) and moved[[0, 2, 3, 4, 5, 6, 7]].max() == 0


def test_missing_targets_are_written_as_null() -> None:
    doc = measure(replace(EXACT, missing=("M3",)), START)
    assert [p["name"] for p in doc["mating"]["points"] if p["measured_mm"] is None] == ["M3"]


def test_config_file_overrides_the_demo_cell(tmp_path: Path) -> None:
    f = tmp_path / "cell.yaml"
    f.write_text("noise_um: 0\nnoise_per_m_um: 0\nwrite_reference_points: false\n"
                 "bumped: {name: S1, offset_mm: [1, 0, 0]}\n")
    config = load_tracker_config(f)
    assert config.noise_um == 0.0 and config.bumped == ("S1", (1.0, 0.0, 0.0))
    out = tmp_path / "m.yaml"
    assert main(["--true-pose", DEMO_POSE, "--config", str(f), "--out", str(out)]) == 0
    m = load_measurement(out)
    assert m.instrument_pose is not None and m.reference_points == ()
    with pytest.raises(FitError, match="moving point S1"):
        fit_file(out)


@pytest.mark.parametrize("raw, words", [
    ({"noise": 1}, "unknown key 'noise'"),
    ({"noise_um": "loud"}, "noise_um: expected a number"),
    ({"noise_um": float("nan")}, "must be a finite number"),
    ({"instrument_pose": [1, 2]}, "expected a list of 6 numbers"),
    ({"insertion": "y"}, "'+x' or '-x'"),
    ({"bumped": {"name": "Q9", "offset_mm": [0, 0, 1]}}, "no point named 'Q9'"),
    ({"missing": ["S1", 3]}, "list of point names"),
    ({"moving_points": {"S1": [0, 0]}}, "moving_points.S1"),
])
def test_config_errors_name_the_key(raw, words: str) -> None:
    with pytest.raises(ConfigError) as err:
        config_from_dict(raw)
    assert words in str(err.value)


@pytest.mark.parametrize("args, words", [
    (["--true-pose", "1,2,3"], "expected 6 finite numbers"),
    (["--true-pose", "1,2,3,4,5,x"], "not numbers"),
    (["--true-pose", DEMO_POSE, "--config", "/nonexistent.yaml"], "/nonexistent.yaml: cannot read"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path: Path, capsys, args, words: str) -> None:
    assert main([*args, "--out", str(tmp_path / "m.yaml")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and words in err
    assert list(tmp_path.iterdir()) == []


def test_cli_unwritable_output(tmp_path: Path, capsys) -> None:
    assert main(["--true-pose", DEMO_POSE, "--out", str(tmp_path / "no" / "m.yaml")]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_segment_pose_is_the_hosts_forward_kinematics() -> None:
    from dockctl.host.planning import forward, load_mechanism
    from dockctl.virtual_axes.tracker import segment_pose

    mech = load_mechanism()
    rng = np.random.default_rng(7)
    config = TrackerConfig()
    assert config.zero_pose == tuple(mech.zero_pose.as_array())
    assert config.support_x_mm == tuple(mech.support_x_mm)
    for _ in range(20):
        joints = rng.uniform(-1.0, 1.0, 8) * np.array([100, 50, 50, 10, 100, 50, 50, 10])
        host = forward(mech, joints).poses
        np.testing.assert_allclose(segment_pose(config, tuple(joints)), host, atol=1e-9)


def test_without_true_pose_it_measures_the_published_joints(tmp_path: Path) -> None:
    """The embedded backend's file (virtual_axes/segment_truth.py) is what the tracker reads
    with no --true-pose; neither: one line, exit 2."""
    from dockctl.virtual_axes.segment_truth import ENV_VAR, TruthPublisher

    joints = {f"J{i + 1}": v for i, v in enumerate((1.0, -2.0, 3.0, 0.5, 1.0, -2.0, 3.0, 0.5))}
    publisher = TruthPublisher(lambda: joints)
    publisher.start()
    try:
        env = {"PATH": "/usr/bin:/bin", ENV_VAR: str(publisher.path)}
        proc = subprocess.run([sys.executable, "-m", "dockctl.virtual_axes.tracker", "--out",
                               str(tmp_path / "m.yaml")], capture_output=True, text=True,
                              timeout=60, cwd=ROOT, env=env)
        assert proc.returncode == 0, proc.stderr
    finally:
        publisher.stop()
    assert ENV_VAR not in __import__("os").environ and not publisher.path
    fit = fit_file(tmp_path / "m.yaml")
    from dockctl.host.planning import forward, load_mechanism

    truth = forward(load_mechanism(), np.array(list(joints.values()))).poses
    assert np.linalg.norm(fit.current_pose.as_array()[:3] - truth[:3]) < 0.2
    proc = subprocess.run([sys.executable, "-m", "dockctl.virtual_axes.tracker", "--out",
                           str(tmp_path / "n.yaml")], capture_output=True, text=True,
                          timeout=60, cwd=ROOT, env={"PATH": "/usr/bin:/bin"})
    assert proc.returncode == 2 and ENV_VAR in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "n.yaml").exists()
