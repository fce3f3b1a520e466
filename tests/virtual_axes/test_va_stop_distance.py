"""A stop never travels further than braking from the axis's own speed allows.

The stop ramps (quick stop on the e-stop frame, the fault reaction) start no faster than the
motor turns, and in interpolated position mode the demand never moves faster than 0x607F. A
setpoint stream with a 1.5 mm jump in one slot (150 mm/s) used to be followed at the motor's
step-rate limit (100 mm/s) and then braked from the demand's 150 mm/s at 0x6085 = 50 mm/s²:
J1 and J5 ran ~100 mm into their end stops.
"""

from __future__ import annotations

import pytest
from test_va_drive_frames import TICKS_PER_SLOT, hold_after_stop

from dockctl.protocol import ESTOP
from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import OpMode, State
from dockctl.protocol.frames import Sync
from dockctl.protocol.pdo import SetpointPdo

NODE = 1
TICK_S = 0.001
#: one grating line (10 µm) of feedback quantisation and a tick of motion at the stop
SLACK_MM = 0.05


def _stop_distance_mm(velocity_mm_s: float, decel_mm_s2: float) -> float:
    return velocity_mm_s ** 2 / (2.0 * decel_mm_s2)


def _stream_with_jump(rig, jump_counts: int, ticks_after_start: int) -> None:
    """Slot 0 where the drive stands, every later slot ``jump_counts`` away; start SYNC, run."""
    start = rig.drives.drive(NODE).position_actual
    for k in range(40):
        rig.send_message(SetpointPdo(NODE, start + (jump_counts if k else 0), k))
    rig.control(NODE, 0x1F, OpMode.INTERPOLATED_POSITION)
    rig.send_message(Sync(1))
    rig.step(ticks_after_start)


@pytest.mark.parametrize("ticks_after_start", [3, 6, 9, 12, 20, 40])
def test_a_quick_stop_mid_jump_travels_no_further_than_braking_from_the_current_speed(
        rig, ticks_after_start: int) -> None:
    hold_after_stop(rig, NODE)
    rig.enable(NODE, OpMode.INTERPOLATED_POSITION)
    drive = rig.drives.drive(NODE)
    decel = rig.sdo_read(NODE, od.QUICK_STOP_DECELERATION) / 1000.0  # counts/s² -> mm/s²
    vmax = rig.sdo_read(NODE, od.MAX_PROFILE_VELOCITY) / 1000.0  # counts/s -> mm/s
    _stream_with_jump(rig, 1500, ticks_after_start)  # 1.5 mm in one 10 ms slot: 150 mm/s
    at_stop = rig.drives.true_position(NODE)
    speed = abs(drive.physics.motor_velocity_steps_s) * drive.physics.au_per_step
    assert speed <= vmax * 1.001, f"the motor followed the jump at {speed:.1f} mm/s"
    lag = abs(drive.demand - drive.physics.motor_state_counts()[0] - drive.offset_counts) / 1000
    rig.send_message(ESTOP)
    rig.step(1)
    assert drive.sm.state is State.QUICK_STOP_ACTIVE
    rig.step(4000)
    travel = abs(rig.drives.true_position(NODE) - at_stop)
    allowed = _stop_distance_mm(speed, decel) + lag + SLACK_MM
    assert travel <= allowed, (f"stop from {speed:.1f} mm/s at {decel:g} mm/s² (demand {lag:.2f} "
                               f"mm ahead) travelled {travel:.2f} mm, braking allows "
                               f"{allowed:.2f} mm")
    assert travel <= 1.5 + _stop_distance_mm(vmax, decel) + SLACK_MM


def test_a_quick_stop_while_streaming_steadily_brakes_from_the_stream_speed(rig) -> None:
    hold_after_stop(rig, NODE)
    rig.enable(NODE, OpMode.INTERPOLATED_POSITION)
    drive = rig.drives.drive(NODE)
    start = drive.position_actual
    for k in range(60):
        rig.send_message(SetpointPdo(NODE, start + 200 * k, k))  # 20 mm/s
    rig.control(NODE, 0x1F, OpMode.INTERPOLATED_POSITION)
    rig.send_message(Sync(1))
    rig.step(30 * TICKS_PER_SLOT)
    at_stop = rig.drives.true_position(NODE)
    rig.send_message(ESTOP)
    rig.step(4000)
    travel = abs(rig.drives.true_position(NODE) - at_stop)
    # 20 mm/s at 0x6085 = 50 mm/s²: 4 mm
    assert travel == pytest.approx(_stop_distance_mm(20.0, 50.0), abs=0.1)
