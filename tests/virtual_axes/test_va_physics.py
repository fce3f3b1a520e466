"""Axis physics: quantisation, following, step-rate limit, switches, end stops, determinism."""

from __future__ import annotations

import dataclasses

import pytest

from dockctl.protocol.joints import joint
from dockctl.virtual_axes.drive_config import config_from_dict
from dockctl.virtual_axes.physics import AxisPhysics

TICK_S = 0.001


def axis(name: str, **changes):
    config = config_from_dict({"axes": {name: changes}} if changes else None)
    return next(a for a in config.axes if a.name == name)


def physics_of(config) -> AxisPhysics:
    """The physics of a joint whose drive the host configured with the joint table's scaling."""
    return AxisPhysics(config, TICK_S, joint(config.name).scaling.counts_per_unit)


def run(physics: AxisPhysics, demand_counts: float, ticks: int) -> None:
    for _ in range(ticks):
        physics.tick(demand_counts)


def test_linear_feedback_is_quantised_to_the_10_um_scale() -> None:
    p = physics_of(axis("J1", initial_position_mm=0.0, power_up_counts=0))
    assert p.quantum_counts == 10
    seen = set()
    start = p.raw_counts
    for k in range(1, 40):  # 1 µm demand steps
        run(p, start + k, 20)
        seen.add(p.raw_counts - start)
        # the carriage sits on a whole microstep (1.5625 µm)
        steps = p.true_position_au / p.au_per_step
        assert steps == pytest.approx(round(steps), abs=1e-6)
    assert seen <= {0, 10, 20, 30, 40}
    assert {10, 20, 30} <= seen


def test_rotary_encoder_on_the_motor_gives_0_0004_deg_counts() -> None:
    p = physics_of(axis("J4", initial_position_deg=0.0, power_up_counts=0))
    assert p.quantum_counts == 1
    assert p.counts_per_au == pytest.approx(2500.0)
    run(p, p.raw_counts + 2500, 200)  # one degree
    assert p.true_position_au == pytest.approx(1.0, abs=p.au_per_step)
    assert p.raw_counts == pytest.approx(2500, abs=1)


def test_rotary_encoder_on_the_table_is_coarser() -> None:
    p = physics_of(
        axis("J8", encoder_location="output", initial_position_deg=0.0, power_up_counts=0)
    )
    assert p.quantum_counts == 90  # 360/10000 deg per line = 90 counts of 0.0004 deg


def test_following_lags_and_respects_the_step_rate() -> None:
    cfg = axis("J2", initial_position_mm=0.0, power_up_counts=0, max_step_rate_hz=6400.0)
    p = physics_of(cfg)
    run(p, 100_000.0, 1000)  # 100 mm away: the step rate limits to 6400 µsteps/s = 10 mm/s
    assert p.true_position_au == pytest.approx(10.0, abs=0.01)
    fast = physics_of(axis("J2", initial_position_mm=0.0, power_up_counts=0))
    fast.tick(100.0)  # 0.1 mm step demand: the first-order lag (2 ms) takes a third per tick
    assert fast.true_position_au == pytest.approx(0.1 / 3, abs=fast.au_per_step)
    fast.tick(1000.0)  # a big step: 64 000 µsteps/s = 64 µsteps = 0.1 mm per tick at most
    assert fast.true_position_au == pytest.approx(0.1 / 3 + 0.1, abs=fast.au_per_step)
    run(fast, 1000.0, 50)
    assert fast.true_position_au == pytest.approx(1.0, abs=fast.au_per_step)


def test_integration_is_deterministic() -> None:
    cfg = axis("J3")
    a, b = physics_of(cfg), physics_of(cfg)
    demands = [a.raw_counts + 37.3 * k for k in range(3000)]
    for d in demands:
        a.tick(d)
        b.tick(d)
    assert a.true_position_au == b.true_position_au
    assert a.raw_counts == b.raw_counts


def test_switches_sit_beyond_the_stroke() -> None:
    cfg = axis("J2", initial_position_mm=0.0, power_up_counts=0)
    p = physics_of(cfg)
    assert (p.neg_limit, p.pos_limit, p.home_switch) == (False, False, True)
    run(p, p.raw_counts + 51_000, 3000)  # 51 mm: past the +50 mm stroke, before the switch
    assert not p.pos_limit
    run(p, p.raw_counts + 2_000, 3000)  # 53 mm > 52 mm switch
    assert p.pos_limit
    run(p, p.raw_counts + 10_000, 3000)  # into the end stop at 55 mm: the motor stalls
    assert p.true_position_au <= p.pos_stop_au
    assert p.true_position_au == pytest.approx(55.0, abs=0.01)


def test_home_switch_polarity() -> None:
    p = physics_of(axis("J2", initial_position_mm=-1.0, home_switch_side="negative"))
    assert p.home_switch
    q = physics_of(axis("J2", initial_position_mm=-1.0))
    assert not q.home_switch


def test_stall_loses_steps_and_the_sensor_sees_it() -> None:
    p = physics_of(axis("J1", initial_position_mm=0.0, power_up_counts=0))
    p.inject_stall(100)
    run(p, 2000.0, 100)
    assert p.true_position_au == 0.0
    assert p.raw_counts == 0
    assert p.step_count > 0  # the step generator went on counting


def test_missed_steps_and_encoder_glitch() -> None:
    p = physics_of(axis("J1", initial_position_mm=0.0, power_up_counts=0))
    p.inject_missed_steps(64)  # 0.1 mm
    run(p, 1000.0, 200)
    assert p.true_position_au == pytest.approx(0.9, abs=0.002)
    before = p.raw_counts
    p.inject_encoder_glitch(500, 3)
    assert p.raw_counts == before + 500
    run(p, 1000.0, 3)
    assert p.raw_counts == before


def test_every_lasting_encoder_glitch_is_a_jump_of_its_own() -> None:
    """0x2020:05 written twice with the same value: two jumps (the second is not lost in the
    first's offset), so a drive glitched before shows the next glitch as well."""
    p = physics_of(axis("J1", initial_position_mm=0.0, power_up_counts=0))
    before = p.raw_counts
    p.inject_encoder_glitch(3000, 0)
    assert p.raw_counts == before + 3000
    p.inject_encoder_glitch(3000, 0)
    assert p.raw_counts == before + 6000


def test_power_up_forgets_the_counter_but_not_the_place() -> None:
    p = physics_of(axis("J1", initial_position_mm=12.0, power_up_counts=0))
    run(p, 3000.0, 500)
    where = p.true_position_au
    p.power_up(123_456)
    assert p.true_position_au == where
    assert p.raw_counts == 123_456


def test_config_rejects_unknown_and_out_of_range_keys() -> None:
    from dockctl.virtual_axes.errors import ConfigError

    with pytest.raises(ConfigError, match="lead_nm"):
        config_from_dict({"axes": {"J1": {"lead_nm": 5}}})
    with pytest.raises(ConfigError, match="gear_ratio"):
        config_from_dict({"axes": {"J1": {"gear_ratio": 90}}})  # not a linear key
    with pytest.raises(ConfigError, match="tick_hz"):
        config_from_dict({"tick_hz": 100})
    with pytest.raises(ConfigError, match="J9"):
        config_from_dict({"axes": {"J9": {}}})
    with pytest.raises(ConfigError, match="duplicate"):
        config_from_dict({"axes": {"J1": {"node_id": 2}}})
    cfg = config_from_dict({"defaults": {"microsteps": 32, "lead_mm": 10.0}})
    assert all(a.microsteps == 32 for a in cfg.axes)
    assert cfg.axes[0].lead_mm == 10.0 and cfg.axes[3].gear_ratio == 90.0
    assert dataclasses.is_dataclass(cfg)
