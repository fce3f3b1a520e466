"""The fault matrix's rig configurations differ from the shipped ones only where they say."""

from __future__ import annotations

import yaml
from fault_configs import SHIPPED_DRIVES, SHIPPED_MACHINE, write_rig_configs


def _flat(d, prefix=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _flat(v, (*prefix, str(k)))
    else:
        yield prefix, d


def _changed(a: dict, b: dict) -> set[tuple[str, ...]]:
    fa, fb = dict(_flat(a)), dict(_flat(b))
    return {k for k in fa.keys() | fb.keys() if fa.get(k) != fb.get(k)}


def test_rig_configs_change_only_homing_speeds_and_power_up_positions(tmp_path):
    drives, machine = write_rig_configs(tmp_path)
    shipped_m = yaml.safe_load(SHIPPED_MACHINE.read_text())
    changed = _changed(shipped_m, yaml.safe_load(machine.read_text()))
    assert changed, "the rig's homing is the shipped one"
    assert all(k[:2] == ("homing", "joints") and k[3] in ("search_speed", "latch_speed",
                                                          "acceleration") for k in changed), changed
    shipped_d = yaml.safe_load(SHIPPED_DRIVES.read_text())
    changed = _changed(shipped_d, yaml.safe_load(drives.read_text()))
    assert all(k[0] == "axes" and k[2].startswith("initial_position_") for k in changed), changed
