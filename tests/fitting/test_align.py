"""The fine alignment loop against a fake mechanism and the virtual tracker; the measurement
command; the poses of a dock from a fit."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

import numpy as np
import pytest

from dockctl.host.errors import InputError
from dockctl.host.fitting import (AlignmentFault, AlignSettings, AlignTarget, FitError,
                                  FitOptions, align, dock_from_measurement, dock_poses,
                                  load_measurement, run_measure_command)
from dockctl.host.fitting.rigid import Transform, pose_difference
from dockctl.host.planning import Pose
from dockctl.virtual_axes.tracker import TrackerConfig, write_measurement

from fitting_helpers import EXACT, FIXED_15UM, GOAL, MECHANISM, START, fit_file, measure_file


class FakeMechanism:
    """Applies every pose jog exactly; the tracker measures its true pose with noise."""

    def __init__(self, tmp: Path, pose, config: TrackerConfig = FIXED_15UM,
                 jog_gain: float = 1.0) -> None:
        self.tmp, self.pose, self.config = tmp, np.array(pose, dtype=float), config
        self.jog_gain = jog_gain
        self.jogs: list[Pose] = []
        self.n = 0

    def measure(self) -> Path:
        self.n += 1
        return write_measurement(self.config, tuple(self.pose), self.tmp / f"m{self.n}.yaml",
                                 seed=100 + self.n)

    def jog(self, delta: Pose) -> None:
        self.jogs.append(delta)
        self.pose = self.pose + self.jog_gain * delta.as_array()


def _true_contact() -> np.ndarray:
    goal = Transform.from_pose(GOAL)
    return np.concatenate([goal.translation_mm - 20.0 * goal.axis(), GOAL[3:]])


def test_align_converges_from_half_a_millimetre(tmp_path: Path) -> None:
    start = np.array(GOAL) + [0.3, -0.3, 0.28, 0.05, -0.03, 0.02]  # 0.5 mm, 0.05 deg
    mech = FakeMechanism(tmp_path, start)
    result = align(mech.measure, mech.jog, MECHANISM, AlignSettings())
    assert result.converged
    assert 2 <= len(result.iterations) <= 3
    assert result.iterations[0].jogged and not result.iterations[-1].jogged
    assert result.iterations[0].error_mm == pytest.approx(0.5, abs=0.05)
    true_error = pose_difference(mech.pose, np.array(GOAL))
    assert np.linalg.norm(true_error[:3]) <= 0.02
    assert np.abs(true_error[3:]).max() <= AlignSettings().tolerance_deg
    assert result.iterations[-1].error_mm <= 0.5 * AlignSettings().tolerance_mm
    assert len(mech.jogs) == len(result.iterations) - 1
    first = np.array(result.iterations[0].correction)
    np.testing.assert_allclose(mech.jogs[0].as_array(), first)
    assert [i["index"] for i in result.to_json()["iterations"]] == list(
        range(1, len(result.iterations) + 1))


def test_a_jog_that_falls_short_still_converges(tmp_path: Path) -> None:
    """The fused estimate assumes exact jogs; a mechanism that moves 80 % of each jog only
    needs more iterations."""
    mech = FakeMechanism(tmp_path, np.array(GOAL) + [0.4, 0.2, -0.2, 0.02, 0, 0], EXACT,
                         jog_gain=0.8)
    result = align(mech.measure, mech.jog, MECHANISM, AlignSettings(max_iterations=12))
    assert result.converged and len(result.iterations) > 3
    assert np.linalg.norm(pose_difference(mech.pose, np.array(GOAL))[:3]) <= 0.02
    errors = [i.measured_error_mm for i in result.iterations]
    assert errors[0] > errors[1] > errors[-1]


def test_fused_estimate_is_the_mean_of_the_carried_forward_errors(tmp_path: Path) -> None:
    mech = FakeMechanism(tmp_path, np.array(GOAL) + [0.5, 0, 0, 0, 0, 0])
    result = align(mech.measure, mech.jog, MECHANISM, AlignSettings(max_iterations=2))
    first, second = result.iterations
    assert first.error_mm == pytest.approx(first.measured_error_mm)
    measured_2 = pose_difference(second.target_pose.as_array(), second.current_pose.as_array())
    np.testing.assert_allclose(second.correction, measured_2 / 2, atol=1e-12)  # (e1 - j1 + e2)/2


def test_align_to_contact(tmp_path: Path) -> None:
    mech = FakeMechanism(tmp_path, _true_contact() + [0.2, 0.1, 0, 0, 0.01, 0])
    result = align(mech.measure, mech.jog, MECHANISM,
                   AlignSettings(target=AlignTarget.CONTACT, tolerance_mm=0.03))
    assert result.converged
    assert np.linalg.norm(pose_difference(mech.pose, _true_contact())[:3]) <= 0.03


def test_oversized_correction_is_a_fault_and_nothing_moves(tmp_path: Path) -> None:
    mech = FakeMechanism(tmp_path, np.array(GOAL) + [3.0, 0, 0, 0, 0, 0])
    with pytest.raises(AlignmentFault) as err:
        align(mech.measure, mech.jog, MECHANISM, AlignSettings(max_correction_mm=2.0))
    assert err.value.exit_code == 3
    assert "exceeds the bound 2 mm" in str(err.value) and "not jogged" in str(err.value)
    assert mech.jogs == []
    assert len(err.value.iterations) == 1 and not err.value.iterations[0].jogged
    with pytest.raises(AlignmentFault, match="0.2 deg"):
        mech2 = FakeMechanism(tmp_path, np.array(GOAL) + [0, 0, 0, 0.5, 0, 0])
        align(mech2.measure, mech2.jog, MECHANISM, AlignSettings())


def test_a_sudden_large_error_is_a_fault_even_when_averaged(tmp_path: Path) -> None:
    """Something knocked the segment 3 mm between two measurements: the mean of the two
    errors is under the bound, the new measurement alone is not."""
    mech = FakeMechanism(tmp_path, np.array(GOAL) + [0.3, 0, 0, 0, 0, 0])
    shoves = iter([np.array([-2.9, 0, 0, 0, 0, 0])])

    def jog(delta: Pose) -> None:
        mech.jog(delta)
        mech.pose = mech.pose + next(shoves)

    with pytest.raises(AlignmentFault, match="exceeds the bound 2 mm") as err:
        align(mech.measure, jog, MECHANISM, AlignSettings())
    assert len(err.value.iterations) == 2 and err.value.iterations[1].error_mm < 2.0


def test_out_of_iterations_is_not_converged_and_the_last_fit_is_not_jogged(tmp_path) -> None:
    mech = FakeMechanism(tmp_path, np.array(GOAL) + [0.5, 0, 0, 0, 0, 0])
    result = align(mech.measure, mech.jog, MECHANISM, AlignSettings(max_iterations=1))
    assert not result.converged and mech.jogs == []
    assert len(result.iterations) == 1 and not result.iterations[0].jogged


def test_align_accepts_parsed_measurements_and_checks_the_encoders(tmp_path: Path) -> None:
    path = measure_file(tmp_path, EXACT, pose=GOAL)
    result = align(lambda: load_measurement(path), lambda d: None, MECHANISM,
                   encoder_pose=lambda: Pose.from_sequence(GOAL))
    assert result.converged and len(result.iterations) == 1
    with pytest.raises(FitError, match="disagrees with the encoder pose"):
        align(lambda: path, lambda d: None, MECHANISM,
              encoder_pose=lambda: Pose.from_sequence(np.array(GOAL) + [0, 0, 2, 0, 0, 0]))


def test_bad_settings_refused() -> None:
    with pytest.raises(InputError, match="tolerance_mm must be > 0"):
        AlignSettings(tolerance_mm=0.0)
    with pytest.raises(InputError, match="max_iterations must be >= 1"):
        AlignSettings(max_iterations=0)
    with pytest.raises(InputError, match="stop_fraction must be in"):
        AlignSettings(stop_fraction=0.0)


def test_dock_poses_standoff_then_insertion_along_the_axis(tmp_path: Path) -> None:
    path = measure_file(tmp_path)
    poses = dock_poses(fit_file(path), MECHANISM)
    fit, same = dock_from_measurement(path, MECHANISM, FitOptions(trials=5))
    assert same == poses and fit.trials == 5
    np.testing.assert_allclose(poses.standoff_pose.as_array(), GOAL, atol=1e-3)
    np.testing.assert_allclose(poses.insertion_pose.as_array(), _true_contact(), atol=1e-3)
    step = poses.insertion_pose.as_array() - poses.standoff_pose.as_array()
    np.testing.assert_allclose(step[3:], 0.0, atol=1e-12)
    assert poses.insertion_mm == 20.0
    assert np.linalg.norm(step[:3]) == pytest.approx(20.0)
    np.testing.assert_allclose(step[:3] / 20.0, poses.axis, atol=1e-9)


def test_measure_command_writes_a_file(tmp_path: Path) -> None:
    command = shlex.join([sys.executable, "-m", "dockctl.virtual_axes.tracker", "--true-pose",
                          "{pose}", "--out", "{out}", "--seed", "3"])
    pose = Pose.from_sequence(np.array(START) + [1.0, 0, 0, 0, 0, 0])
    out = run_measure_command(command, tmp_path / "m.yaml", timeout_s=60, pose=pose)
    fit = fit_file(out)
    assert np.linalg.norm(fit.current_pose.as_array()[:3] - pose.as_array()[:3]) < 0.2
    with pytest.raises(InputError, match="no pose to give it"):
        run_measure_command(command, tmp_path / "n.yaml")


@pytest.mark.parametrize("command, error, words", [
    ("tracker --out somewhere", InputError, "must contain {out}"),
    ("'unbalanced {out}", InputError, "cannot split"),
    ("/nonexistent/program {out}", InputError, "program not found"),
    (f"{sys.executable} -c 'import sys; print(\"no target\", file=sys.stderr); sys.exit(3)' "
     "{out}", AlignmentFault, "exited 3: no target"),
    (f"{sys.executable} -c 'pass' {{out}}", AlignmentFault, "wrote nothing"),
])
def test_measure_command_failures(tmp_path: Path, command: str, error, words: str) -> None:
    with pytest.raises(error) as err:
        run_measure_command(command, tmp_path / "m.yaml", timeout_s=60)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_measure_command_timeout(tmp_path: Path) -> None:
    command = f"{sys.executable} -c 'import time; time.sleep(30)' {{out}}"
    with pytest.raises(AlignmentFault, match="timed out after 0.5 s"):
        run_measure_command(command, tmp_path / "m.yaml", timeout_s=0.5)


def test_measure_command_refuses_an_existing_file(tmp_path: Path) -> None:
    old = tmp_path / "m.yaml"
    old.write_text("old")
    with pytest.raises(InputError, match="already exists"):
        run_measure_command("true {out}", old)
    assert old.read_text() == "old"
