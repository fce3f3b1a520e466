"""``dock --goal-from`` and ``align --measure`` end to end on the embedded virtual axes.

The virtual tracker measures the virtual drives' ground truth; the asserts are on that ground
truth (read from the embedded backend before it stops) and on the recorded events.
"""

from __future__ import annotations

import json
import shlex
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from dockctl.host.cli import main
from dockctl.host.executor.config import load_machine_config
from dockctl.host.executor.fit_dock import check_encoders
from dockctl.host.fitting import FitError
from dockctl.host.planning import JOINT_NAMES, Pose, forward
from dockctl.host.recording import read_recording
from dockctl.virtual_axes.embedded import EmbeddedBackend
from dockctl.virtual_axes.tracker import TrackerConfig, rotation_matrix

from fitting_helpers import MECHANISM, ROOT, fit_file, measure_file

NEAR_ZERO = str(ROOT / "tests" / "executor" / "drives-near-zero.yaml")
FAST = ["--select", "fastest", "--population", "24", "--iterations", "15",
        "--drive-config", NEAR_ZERO]
#: Where homing leaves the segment (every joint at zero).
HOMED = tuple(float(v) for v in forward(MECHANISM, np.zeros(8)).poses)


def _cell(contact: tuple[float, ...], standoff_mm: float, **kwargs) -> TrackerConfig:
    """The demo cell with the mating segment placed so that contact is ``contact``."""
    xyz = np.asarray(contact[:3]) - rotation_matrix(*contact[3:]) @ np.array([2600.0, 0, 0])
    return replace(TrackerConfig(), mating_pose=(*map(float, xyz), *contact[3:]),
                   standoff_mm=standoff_mm, **kwargs)


@pytest.fixture
def truth(monkeypatch) -> list[np.ndarray]:
    """The embedded drives' true joint positions, captured as each backend stops."""
    seen: list[np.ndarray] = []
    stop = EmbeddedBackend.stop

    def capturing_stop(self) -> None:
        if self.drive_set is not None:
            t = self.true_positions()
            seen.append(np.array([t[n] for n in JOINT_NAMES]))
        stop(self)

    monkeypatch.setattr(EmbeddedBackend, "stop", capturing_stop)
    return seen


def _machine(tmp: Path, speed_mm_s: float = 2.0) -> Path:
    text = (ROOT / "configs" / "machine.yaml").read_text()
    out = tmp / "machine.yaml"
    out.write_text(text.replace("insertion_speed_mm_s: 1.0", f"insertion_speed_mm_s: {speed_mm_s}"))
    assert load_machine_config(out).fitting.insertion_speed_mm_s == speed_mm_s
    return out


def _run(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _pose_error(a, b) -> tuple[float, float]:
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    return float(np.linalg.norm(d[:3])), float(np.max(np.abs(d[3:])))


def _topic_messages(path, topic: str) -> list[dict]:
    """Every message of one JSON channel of a recording (read with the mcap library)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [json.loads(m.data) for _, c, m in make_reader(f).iter_messages(topics=[topic])]


def test_dock_goal_from_ends_at_contact(tmp_path, capsys, truth):
    contact = (476.0, 142.5, 1214.6, 0.05, 0.04, 0.1)
    path = measure_file(tmp_path, _cell(contact, standoff_mm=3.0), pose=HOMED, seed=3)
    fit = fit_file(path)
    rec = tmp_path / "dock.mcap"
    code, out, err = _run(capsys, ["dock", "--goal-from", str(path), "--record", str(rec),
                                   "--machine", str(_machine(tmp_path)), "--json", *FAST])
    assert code == 0, err
    summary = json.loads(out)
    assert "moving the virtual segment" not in err  # measured where it stands: no approach
    assert summary["encoder_difference_mm"] < 0.2
    # ground truth: the segment stands at the fitted contact pose (and near the true one)
    true_pose = forward(MECHANISM, truth[-1]).poses
    mm, deg = _pose_error(true_pose, fit.contact_pose.as_array())
    assert mm < 0.05 and deg < 0.01, (true_pose, fit.contact_pose)
    assert _pose_error(true_pose, contact)[0] < 0.3  # the fit's own error (frame fitted)
    # the insertion was slow: 3 mm at <= 2 mm/s
    assert summary["insertion_time_s"] >= 1.5
    r = read_recording(rec)
    assert r.plan is not None and r.plan["fit"]["goal_pose"] == fit.to_json()["goal_pose"]
    fits = _topic_messages(rec, "/fit")
    assert len(fits) == 1 and fits[0]["goal_pose"] == fit.to_json()["goal_pose"]
    assert set(fits[0]["goal_sigma"]) == set(fit.to_json()["goal_sigma"])
    assert fits[0]["moving"]["rms_mm"] == pytest.approx(fit.moving.rms_mm)
    events = {e.reason: e for e in r.events if e.kind == "motion"}
    assert events["fit"].fields["goal_x_mm"] == pytest.approx(fit.goal_pose.x_mm)
    assert events["fit"].fields["moving_residual_max_mm"] == pytest.approx(fit.moving.max_mm)
    assert events["fit"].fields["goal_sigma_y_mm"] > 0.0
    assert events["segment insertion"].fields["speed_mm_s"] == 2.0
    assert "final pose verified" in events
    assert not any(e.kind == "estop" for e in r.events)


def test_align_measure_ends_within_tolerance(tmp_path, capsys, truth):
    # the true contact pose is 0.54 mm / 0.04 deg from where homing leaves the segment
    contact = (HOMED[0] + 0.4, HOMED[1] - 0.3, HOMED[2] + 0.2, 0.03, -0.02, 0.04)
    cell = _cell(contact, standoff_mm=20.0)
    cfg = tmp_path / "tracker.yaml"
    cfg.write_text(yaml.safe_dump({"mating_pose": list(cell.mating_pose), "noise_um": 5.0,
                                   "noise_per_m_um": 2.0}))
    cmd = shlex.join([sys.executable, "-m", "dockctl.virtual_axes.tracker", "--config",
                      str(cfg), "--out", "{out}"])
    rec = tmp_path / "align.mcap"
    code, out, err = _run(capsys, ["align", "--measure", cmd, "--record", str(rec),
                                   "--json", "--drive-config", NEAR_ZERO])
    assert code == 0, err
    result = json.loads(out)
    assert result["converged"]
    assert 2 <= len(result["iterations"]) <= 3
    mm, deg = _pose_error(forward(MECHANISM, truth[-1]).poses, contact)
    assert mm <= 0.02 and deg <= 0.01, (mm, deg)
    r = read_recording(rec)
    motion = [e for e in r.events if e.kind == "motion"]
    iterations = [e for e in motion if e.reason == "align iteration"]
    assert [e.fields["iteration"] for e in iterations] == \
        [i["index"] for i in result["iterations"]]
    assert sum(e.reason == "align jog" for e in motion) == \
        sum(i["jogged"] for i in result["iterations"]) >= 1
    assert any(e.reason == "align done" and e.fields["converged"] for e in motion)
    assert (tmp_path / "align-measure-1.yaml").is_file()  # the measurements are kept


def test_align_correction_above_the_bound_is_a_fault(tmp_path, capsys, truth):
    contact = (HOMED[0] + 3.0, *HOMED[1:])  # 3 mm off: above the 2 mm bound
    cell = _cell(contact, standoff_mm=20.0)
    cfg = tmp_path / "tracker.yaml"
    cfg.write_text(yaml.safe_dump({"mating_pose": list(cell.mating_pose)}))
    cmd = shlex.join([sys.executable, "-m", "dockctl.virtual_axes.tracker", "--config",
                      str(cfg), "--out", "{out}"])
    rec = tmp_path / "align.mcap"
    code, out, err = _run(capsys, ["align", "--measure", cmd, "--record", str(rec),
                                   "--drive-config", NEAR_ZERO])
    assert code == 3, err
    assert "exceeds the bound" in err.strip().splitlines()[-1]
    np.testing.assert_allclose(truth[-1], 0.0, atol=0.02)  # homed at zero, nothing jogged
    r = read_recording(rec)
    assert r.setpoints.positions.shape[0] == 0  # nothing was streamed
    assert not any(e.reason == "align jog" for e in r.events)
    assert any(e.kind == "fault" and "exceeds the bound" in e.reason for e in r.events)


def _bumped(tmp: Path) -> Path:
    cell = replace(_cell((476.0, 142.5, 1214.6, 0, 0, 0), 3.0), bumped=("S3", (0.0, 0.8, 0.0)))
    return measure_file(tmp, cell, pose=HOMED)


def _nan(tmp: Path) -> Path:
    good = measure_file(tmp, _cell((476.0, 142.5, 1214.6, 0, 0, 0), 3.0), pose=HOMED)
    bad = tmp / "nan.yaml"
    bad.write_text(good.read_text().replace("standoff_mm: 3.0", "standoff_mm: .nan"))
    return bad


def _unreachable(tmp: Path) -> Path:
    return measure_file(tmp, _cell((476.0, 142.5, 1300.0, 0, 0, 0), 3.0), pose=HOMED)


@pytest.mark.parametrize("make, needle", [
    (_bumped, "S3"),
    (_nan, "standoff_mm"),
    (_unreachable, "would need"),
])
def test_hostile_measurement_is_one_line_exit_2(tmp_path, capsys, truth, make, needle):
    path = make(tmp_path)
    rec = tmp_path / "x.mcap"
    code, out, err = _run(capsys, ["dock", "--goal-from", str(path), "--record", str(rec),
                                   *FAST])
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0], err
    assert not rec.exists()  # refused before the recording and the bus were opened
    assert truth == []  # no drives were started, nothing moved


def test_encoder_cross_check_names_both_poses(tmp_path):
    fit = fit_file(measure_file(tmp_path, pose=HOMED))
    settings = load_machine_config().fitting
    d_mm, _ = check_encoders(fit, fit.current_pose, settings)
    assert d_mm == 0.0
    off = Pose.from_sequence(fit.current_pose.as_array() + [0, 0.8, 0, 0, 0, 0])
    with pytest.raises(FitError, match=r"disagrees with the encoder pose .*0\.800 mm"):
        check_encoders(fit, off, settings)
