"""replay --execute verifies the recording before any bus is opened (exit 2): crafted
recordings in dockctl's layout — too fast, cut off mid-motion, truncated, foreign."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from dockctl.host.errors import InputError
from dockctl.host.executor.replay import load_replay
from dockctl.host.planning import load_mechanism
from dockctl.host.planning.sampled import verify_samples
from dockctl.host.recording import read_recording

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "multiprocess"))
from crafted import PERIOD_S, quintic_x, truncate, write_setpoints  # noqa: E402


@pytest.fixture(scope="module")
def mech():
    return load_mechanism()


def test_samples_of_a_slow_rest_to_rest_move_pass(mech):
    check = verify_samples(mech, quintic_x(5.0, 6.0), PERIOD_S)
    assert check.ok and check.ratios[1] == pytest.approx(1.875 * 5 / 6 / 20, rel=1e-3)


def test_a_recording_at_40_mm_s_is_refused_naming_the_speed(tmp_path, mech):
    path = write_setpoints(tmp_path / "fast.mcap", quintic_x(32.0, 1.5))  # peak 40 mm/s
    speed = r"velocity: J[15] \|(39\.99|40)\d*\| mm/s vs limit 20 .*VIOLATED"
    with pytest.raises(InputError, match=speed):
        load_replay(read_recording(path), mech, PERIOD_S, 1.0)


def test_the_same_recording_at_half_rate_is_still_refused_on_acceleration_or_jerk(tmp_path, mech):
    """Half the rate halves the speed to 20 mm/s but its acceleration (53 mm/s² → 13) is still
    above 11 mm/s²."""
    path = write_setpoints(tmp_path / "fast.mcap", quintic_x(32.0, 1.5))
    with pytest.raises(InputError, match="accel|jerk|velocity"):
        load_replay(read_recording(path), mech, PERIOD_S, 0.5)


def test_a_stream_cut_off_mid_motion_is_refused_as_not_ending_at_rest(tmp_path, mech):
    q = quintic_x(5.0, 6.0)[:300]  # half way: J1 at 1.56 mm/s
    path = write_setpoints(tmp_path / "cut.mcap", q)
    with pytest.raises(InputError, match="does not end at rest"):
        load_replay(read_recording(path), mech, PERIOD_S, 1.0)


def test_a_truncated_file_is_refused(tmp_path, mech):
    path = truncate(write_setpoints(tmp_path / "torn.mcap", quintic_x(5.0, 6.0)))
    rec = read_recording(path)
    assert rec.salvaged
    with pytest.raises(InputError, match="truncated"):
        load_replay(rec, mech, PERIOD_S, 1.0)


def test_a_window_ending_mid_motion_is_refused(tmp_path, mech):
    path = write_setpoints(tmp_path / "slow.mcap", quintic_x(5.0, 6.0))
    rec = read_recording(path)
    with pytest.raises(InputError, match="does not end at rest"):
        load_replay(rec, mech, PERIOD_S, 1.0, end_s=3.0)
    plan = load_replay(rec, mech, PERIOD_S, 1.0)
    assert len(plan.segments) == 1 and np.allclose(plan.segments[0][-1, 0], 5.0)


def test_a_recording_without_dockctl_metadata_is_refused(tmp_path, mech):
    from mcap.writer import Writer

    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start("other-tool", "")
        w.finish()
    with pytest.raises(InputError, match="not a dockctl recording"):
        load_replay(read_recording(path), mech, PERIOD_S, 1.0)


def test_a_recorded_slot_0_within_quantisation_of_the_plan_passes_a_step_does_not(tmp_path, mech):
    """A stream's slot 0 is the measured position of its run (within quantisation of its
    plan): a replay takes its own; a step there is refused."""
    q = quintic_x(5.0, 6.0)
    q[0, 2] += 0.008  # J3 measured 8 µm off its plan
    plan = load_replay(read_recording(write_setpoints(tmp_path / "q.mcap", q)), mech,
                       PERIOD_S, 0.5)
    assert plan.segments[0][0, 2] == pytest.approx(0.0, abs=1e-6)
    q[0, 2] += 0.5
    with pytest.raises(InputError, match="starts with a step: J3 0.508 mm"):
        load_replay(read_recording(write_setpoints(tmp_path / "s.mcap", q)), mech, PERIOD_S, 1.0)
