"""The fault matrix's test-rig configurations, made at run time from the shipped ones.

Drives: ``configs/virtual-drives.yaml`` as shipped (the lifts' load, their brakes and every other
setting kept), with only the power-up positions moved just below the home-switch edges, as in
``drives-at-home.yaml``: a row's homing is short, and whatever the lifts do after a stop is what
the shipped drives would do.

Host: ``configs/machine.yaml`` as shipped with faster homing moves only (search, latch and
acceleration of ``homing.joints``): a test-rig choice that shortens every row's homing; no
monitor, limit, tolerance or timeout is changed (``test_rig_configs_change_only_homing_speeds``
checks it).
"""

from __future__ import annotations

import copy
from pathlib import Path

import yaml
from mp_rig import AT_HOME, ROOT

SHIPPED_DRIVES = ROOT / "configs" / "virtual-drives.yaml"
SHIPPED_MACHINE = ROOT / "configs" / "machine.yaml"
#: the rig's homing moves (mm/s, mm/s², deg/s for J4/J8), within the host's own bounds
#: (host/devices/settings.py: speeds up to 20, acceleration up to 11): the latch, 2 mm/s as
#: shipped, is where most of a homing's time goes
FAST_HOMING_LINEAR = {"search_speed": 20.0, "latch_speed": 10.0, "acceleration": 11.0}
FAST_HOMING_ROTARY = {"search_speed": 20.0, "latch_speed": 5.0, "acceleration": 11.0}
ROTARY = ("J4", "J8")


def rig_drives(shipped: dict, at_home: dict) -> dict:
    """The shipped drive configuration with ``at_home``'s power-up positions."""
    out = copy.deepcopy(shipped)
    axes = out.setdefault("axes", {})
    for joint, spec in at_home["axes"].items():
        axes.setdefault(joint, {})
        for key in ("initial_position_mm", "initial_position_deg"):
            if key in spec:
                axes[joint][key] = spec[key]
    return out


def rig_machine(shipped: dict) -> dict:
    """The shipped machine configuration with the rig's faster homing moves."""
    out = copy.deepcopy(shipped)
    for joint, spec in out["homing"]["joints"].items():
        spec.update(FAST_HOMING_ROTARY if joint in ROTARY else FAST_HOMING_LINEAR)
    return out


def _load(path: Path) -> dict:
    return yaml.safe_load(path.read_text())


def write_rig_configs(out_dir: Path) -> tuple[Path, Path]:
    """(drive config, machine config) of the rig, written into ``out_dir``."""
    drives = out_dir / "rig-virtual-drives.yaml"
    machine = out_dir / "rig-machine.yaml"
    drives.write_text(yaml.safe_dump(rig_drives(_load(SHIPPED_DRIVES), _load(AT_HOME))))
    machine.write_text(yaml.safe_dump(rig_machine(_load(SHIPPED_MACHINE)), sort_keys=False))
    return drives, machine
