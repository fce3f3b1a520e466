"""The virtual tracker measures the virtual drives' ground truth: the fit finds that pose."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dockctl.host.planning import JOINT_NAMES, forward
from dockctl.virtual_axes import EmbeddedBackend

from fitting_helpers import EXACT, MECHANISM, fit_file, measure_file

# a yawed, pitched, rolled segment: stage 2 moved differently from stage 1 (still rigid:
# 2300 mm between the support points within 1 mm)
DRIVES = """axes:
  J1: {initial_position_mm: 12.0}
  J2: {initial_position_mm: -8.0}
  J3: {initial_position_mm: 5.0}
  J4: {initial_position_deg: 1.5}
  J5: {initial_position_mm: 12.0}
  J6: {initial_position_mm: 14.0}
  J7: {initial_position_mm: -9.0}
  J8: {initial_position_deg: 1.5}
"""


def test_fit_of_the_drives_true_pose(tmp_path: Path) -> None:
    config = tmp_path / "drives.yaml"
    config.write_text(DRIVES)
    backend = EmbeddedBackend(config_path=config)
    backend.start()
    try:
        truth = backend.true_positions()
    finally:
        backend.stop()
    joints = np.array([truth[name] for name in JOINT_NAMES])
    assert joints[1] != joints[5]  # the drives really hold a yawed segment
    fk = forward(MECHANISM, joints)
    assert abs(fk.span_error_mm) < 1.0
    fit = fit_file(measure_file(tmp_path, EXACT, pose=fk.poses))
    np.testing.assert_allclose(fit.current_pose.as_array(), fk.poses, atol=1e-4)
    assert abs(fit.current_pose.yaw_deg) > 0.5
    assert abs(fit.current_pose.roll_deg - 1.5) < 1e-3  # roll = mean of J4 and J8
