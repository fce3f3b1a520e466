"""The ``fitting`` section of configs/machine.yaml: strict, with defaults when absent."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from dockctl.host.errors import ConfigError
from dockctl.host.executor.config import FittingSettings, load_machine_config
from dockctl.host.executor.align import align_settings
from dockctl.host.executor.fit_dock import fit_options
from dockctl.host.fitting import AlignTarget

MACHINE = Path(__file__).resolve().parents[2] / "configs" / "machine.yaml"


def _without_fitting() -> str:
    text = MACHINE.read_text()
    return text[:text.index("\nfitting:")] + "\n"


def test_shipped_section_loads():
    f = load_machine_config(MACHINE).fitting
    assert f.insertion_speed_mm_s == 1.0 and f.align_max_iterations == 3
    assert f.encoder_tolerance_mm == 0.5 and f.measure_timeout_s == 120.0


def test_absent_section_gives_defaults(tmp_path):
    old = tmp_path / "machine.yaml"
    old.write_text(_without_fitting())
    assert load_machine_config(old).fitting == FittingSettings()


def test_partial_section_keeps_other_defaults(tmp_path):
    path = tmp_path / "machine.yaml"
    path.write_text(_without_fitting() + "fitting:\n  insertion_speed_mm_s: 0.25\n")
    f = load_machine_config(path).fitting
    assert f.insertion_speed_mm_s == 0.25
    assert f.align_tolerance_mm == FittingSettings().align_tolerance_mm


@pytest.mark.parametrize("line, needle", [
    ("insertion_speed: 0.5", "unknown key"),
    ("insertion_speed_mm_s: 0", "must be above 0"),
    ("insertion_speed_mm_s: .nan", "finite"),
    ("align_max_iterations: 0", "below the minimum 1"),
    ("align_max_iterations: 1000", "above the maximum 100"),
    ("encoder_tolerance_deg: fast", "expected a number"),
])
def test_bad_values_name_file_line_and_key(tmp_path, line, needle):
    path = tmp_path / "machine.yaml"
    path.write_text(_without_fitting() + f"fitting:\n  {line}\n")
    with pytest.raises(ConfigError) as err:
        load_machine_config(path)
    message = str(err.value)
    assert needle in message and re.search(r"machine\.yaml:\d+", message), message
    assert "\n" not in message


def test_settings_reach_the_fit_and_the_alignment():
    f = FittingSettings(residual_tolerance_mm=0.3, encoder_tolerance_mm=0.4,
                        align_tolerance_mm=0.03, align_max_correction_deg=0.1)
    options = fit_options(f, trials=10)
    assert (options.residual_tolerance_mm, options.encoder_tolerance_mm, options.trials) == \
        (0.3, 0.4, 10)
    a = align_settings(f, max_iterations=5, target=AlignTarget.STANDOFF)
    assert (a.tolerance_mm, a.max_correction_deg, a.max_iterations, a.target) == \
        (0.03, 0.1, 5, AlignTarget.STANDOFF)
    assert a.fit.trials == 0 and a.fit.residual_tolerance_mm == 0.3
    assert align_settings(f).max_iterations == f.align_max_iterations
