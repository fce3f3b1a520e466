"""configs/machine.yaml into its section dataclasses, and the devices' settings built from it."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest
from dockctl.host.devices.settings import AxesSettings, HomingSpec
from dockctl.host.errors import ConfigError
from dockctl.host.executor.config import MachineConfig, StopSection, load_machine_config
from dockctl.protocol.cia402 import HomingMethod
from dockctl.protocol.timing import DEFAULT_BUFFER_SIZE

MACHINE = Path(__file__).resolve().parents[2] / "configs" / "machine.yaml"


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = MACHINE.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "machine.yaml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def test_every_section_is_a_frozen_dataclass_with_the_file_values() -> None:
    cfg = load_machine_config(MACHINE)
    sections = [f.name for f in dataclasses.fields(MachineConfig)
                if dataclasses.is_dataclass(getattr(cfg, f.name))]
    assert sections == ["stream", "monitors", "timeouts", "homing", "tolerances", "stop",
                        "planning", "fitting"]
    for name in sections:
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(getattr(cfg, name), dataclasses.fields(getattr(cfg, name))[0].name, 0)
    assert (cfg.stream.period_s, cfg.stream.lookahead_s, cfg.stream.period_us) == \
        (0.01, 1.0, 10_000)
    assert cfg.monitors.following_error_mm_deg == (1.0, 1.0, 1.0, 0.2, 1.0, 1.0, 1.0, 0.2)
    assert cfg.timeouts.connect_s == 5.0 and cfg.timeouts.estop_s == 1.0
    assert cfg.homing.sequence == ((2, 6), (1, 5), (0, 4), (3, 7))
    assert cfg.homing.joints[3] == HomingSpec(HomingMethod(19), 10.0, 1.0, 10.0, 0.0, 60.0)
    assert cfg.homing.park_pose is None
    assert cfg.stop.hold_after_stop == (False, False, True, False, False, False, True, False)
    assert (cfg.tolerances.jog_max_mm, cfg.planning.population) == (50.0, 100)
    assert cfg.heartbeat_timeout_s == pytest.approx(3 * 0.1)


def test_the_devices_settings_come_from_the_sections() -> None:
    cfg = load_machine_config(MACHINE)
    strokes = tuple(float(s) for s in range(1, 9))
    s = cfg.axes_settings(strokes)
    assert isinstance(s, AxesSettings)
    assert s.strokes_mm_deg == strokes and s.node_ids == cfg.node_ids
    assert s.homing is cfg.homing.joints
    assert s.hold_after_stop == cfg.stop.hold_after_stop
    assert s.following_error_mm_deg == cfg.monitors.following_error_mm_deg
    assert (s.stream_period_s, s.stream_period_us, s.lookahead_s) == (0.01, 10_000, 1.0)
    assert (s.connect_timeout_s, s.state_timeout_s) == (cfg.timeouts.connect_s,
                                                        cfg.timeouts.state_s)
    assert s.heartbeat_timeout_s == cfg.heartbeat_timeout_s
    assert s.buffer_slots == max(DEFAULT_BUFFER_SIZE, 200)  # 2 x lookahead of 100 slots


def test_optional_sections_and_keys_take_their_defaults(tmp_path: Path) -> None:
    text = MACHINE.read_text(encoding="utf-8")
    start = text.index("stop:\n")
    text = text[:start] + text[text.index("timeouts:\n"):]
    text = re.sub(r"  receive_backlog_limit_s: .*\n", "", text)
    path = tmp_path / "machine.yaml"
    path.write_text(text, encoding="utf-8")
    cfg = load_machine_config(path)
    assert cfg.stop == StopSection()
    assert StopSection().hold_after_stop == (False, False, True, False, False, False, True,
                                             False)
    assert cfg.monitors.receive_backlog_limit_s == 0.5  # min(0.5, lookahead / 2)


def test_a_bad_homing_value_names_file_line_and_the_yaml_key(tmp_path: Path) -> None:
    path = _variant(tmp_path, "J4: {method: 19, search_speed: 10.0",
                    "J4: {method: 19, search_speed: 30.0")
    with pytest.raises(ConfigError) as err:
        load_machine_config(path)
    line = next(i for i, t in enumerate(path.read_text().splitlines(), 1)
                if t.lstrip().startswith("J4: {method"))
    assert str(err.value) == (f"{path}:{line}: homing.joints.J4.search_speed: 30.0 is above "
                              "the maximum 20.0")


def test_the_dock_selection_rule_and_its_margins(tmp_path: Path) -> None:
    cfg = load_machine_config(MACHINE)
    assert cfg.planning.select == "margins"
    assert (cfg.planning.velocity_fraction, cfg.planning.accel_fraction,
            cfg.planning.jerk_fraction) == (1.0, 0.9, 0.8)
    path = _variant(tmp_path, "  jerk_fraction: 0.8", "  jerk_fraction: 1.2")
    with pytest.raises(ConfigError, match=r":\d+: planning.jerk_fraction: 1.2 is above the "
                       "maximum 1.0"):
        load_machine_config(path)
    path = _variant(tmp_path, "  select: margins", "  select: quickest")
    with pytest.raises(ConfigError, match=r"planning.select: 'quickest' is not one of"):
        load_machine_config(path)
