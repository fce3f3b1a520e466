"""A virtual laser tracker: measurement files from a known true pose of the moving segment.

It plays the instrument for tests, benchmarks and the embedded demo: given the true pose of
the moving segment (and, from its configuration, the true pose of the mating segment and of the
instrument), it writes what a tracker would have measured, in the measurement-file format of
docs/fitting.md, with seeded noise ``(noise_um + noise_per_m_um · distance)`` per coordinate, a
per-axis scale error of the instrument and an optional bumped target.

``virtual_axes`` may not import ``host``, so the pose -> rotation convention
(``R = Rz(yaw) Ry(pitch) Rx(roll)``, docs/kinematics.md) is written out again here;
tests/fitting checks that it agrees with the host's.

    python -m dockctl.virtual_axes.tracker --true-pose 500.19,158.33,1220,1.5,1.15,2.3 \\
        --out m.yaml [--config tracker.yaml] [--seed 1]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dockctl.protocol.joints import POSE_AXES
from dockctl.virtual_axes.errors import ConfigError

FORMAT = "dockctl.measurement/1"


def rotation_matrix(yaw_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), segment -> world (docs/kinematics.md), (3, 3)."""
    y_rad, p_rad, r_rad = (math.radians(v) for v in (yaw_deg, pitch_deg, roll_deg))
    cy, sy, cp, sp = math.cos(y_rad), math.sin(y_rad), math.cos(p_rad), math.sin(p_rad)
    cr, sr = math.cos(r_rad), math.sin(r_rad)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def to_world(pose: tuple[float, ...], points_mm: np.ndarray) -> np.ndarray:
    """Points (N, 3) given in the frame whose pose (mm, deg) is ``pose`` -> world frame."""
    return points_mm @ rotation_matrix(*pose[3:6]).T + np.asarray(pose[:3], dtype=float)


def _ring(prefix: str, x_mm: float, radius_mm: float, angles_deg: tuple[float, ...],
          start: int) -> dict[str, tuple[float, float, float]]:
    return {f"{prefix}{start + i}": (x_mm, radius_mm * math.cos(math.radians(a)),
                                     radius_mm * math.sin(math.radians(a)))
            for i, a in enumerate(angles_deg)}


# The demo cell: the mating segment sits on the -x side and is placed so that the fitted goal
# (20 mm standoff) is the goal of configs/scenarios/demo.yaml; targets on 215 mm rings at both
# ends of each 2600 mm segment; the tracker 3.6 m to the side; five floor/wall monuments.
DEMO_MATING_POSE = (-2162.9656, 114.0831, 1301.4367, 0.31, 2.0, 7.9)


@dataclass(frozen=True)
class TrackerConfig:
    """The virtual cell (mm, degrees; noise in µm).

    Attributes:
        instrument_name: written into the file.
        instrument_pose: true instrument frame in the world frame.
        write_reference_points: write reference points (True) or the instrument pose (False).
        reference_points: world coordinates of the monuments.
        noise_um, noise_per_m_um: true 1 sigma per coordinate (fixed + per metre of distance).
        scale_error_ppm: per-axis scale error of the instrument (x, y, z).
        stated_fixed_um, stated_per_m_um, stated_coverage_factor: the accuracy written.
        mating_pose: true pose of the mating segment's frame in the world frame.
        contact_pose: the moving segment's frame in the mating frame at contact.
        mating_points, moving_points: nominal coordinates in each segment's frame.
        standoff_mm, insertion: written into the file's docking section.
        bumped: (point name, world offset mm) of a target knocked out of place, or None.
        missing: names of targets the instrument did not see.
    """

    instrument_name: str = "virtual laser tracker"
    instrument_pose: tuple[float, ...] = (-800.0, -3600.0, 450.0, 75.0, 1.0, -0.5)
    write_reference_points: bool = True
    reference_points: dict[str, tuple[float, ...]] = field(default_factory=lambda: {
        "R1": (-3000.0, -1500.0, 0.0), "R2": (2000.0, -1500.0, 0.0), "R3": (2000.0, 1800.0, 0.0),
        "R4": (-3000.0, 1800.0, 300.0), "R5": (-500.0, 2500.0, 2000.0)})
    noise_um: float = 15.0
    noise_per_m_um: float = 6.0
    scale_error_ppm: tuple[float, ...] = (0.0, 0.0, 0.0)
    stated_fixed_um: float = 15.0
    stated_per_m_um: float = 6.0
    stated_coverage_factor: float = 1.0
    mating_pose: tuple[float, ...] = DEMO_MATING_POSE
    contact_pose: tuple[float, ...] = (2600.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    mating_points: dict[str, tuple[float, ...]] = field(default_factory=lambda: {
        **_ring("M", 1300.0, 215.0, (30.0, 150.0, 210.0, 330.0), 1),
        **_ring("M", -1300.0, 215.0, (0.0, 90.0, 180.0, 270.0), 5)})
    moving_points: dict[str, tuple[float, ...]] = field(default_factory=lambda: {
        **_ring("S", -1300.0, 215.0, (30.0, 150.0, 210.0, 330.0), 1),
        **_ring("S", 1300.0, 215.0, (0.0, 90.0, 180.0, 270.0), 5)})
    standoff_mm: float = 20.0
    insertion: str = "-x"
    bumped: tuple[str, tuple[float, ...]] | None = None
    missing: tuple[str, ...] = ()


def _measure_group(config: TrackerConfig, world_mm: np.ndarray, names: list[str],
                   rng: np.random.Generator) -> np.ndarray:
    """What the instrument reads for true world points (N, 3): instrument frame, mm."""
    world_mm = world_mm.copy()
    if config.bumped is not None and config.bumped[0] in names:
        world_mm[names.index(config.bumped[0])] += np.asarray(config.bumped[1], dtype=float)
    rot = rotation_matrix(*config.instrument_pose[3:6])
    local = (world_mm - np.asarray(config.instrument_pose[:3])) @ rot  # R^T (p - t)
    local = local * (1.0 + 1e-6 * np.asarray(config.scale_error_ppm, dtype=float))
    sigma_mm = (config.noise_um + config.noise_per_m_um
                * np.linalg.norm(local, axis=1) / 1000.0) / 1000.0
    return local + rng.standard_normal(local.shape) * sigma_mm[:, None]


def _points(config: TrackerConfig, nominal: dict[str, tuple[float, ...]], world_mm: np.ndarray,
            rng: np.random.Generator) -> list[dict[str, Any]]:
    names = list(nominal)
    measured = _measure_group(config, world_mm, names, rng)
    return [{"name": n, "nominal_mm": [round(float(v), 4) for v in nominal[n]],
             "measured_mm": None if n in config.missing
             else [round(float(v), 4) for v in measured[i]]} for i, n in enumerate(names)]


def measure(config: TrackerConfig, true_pose: tuple[float, ...], seed: int = 0) -> dict:
    """The measurement document (a dict in the docs/fitting.md format) for a true pose.

    Args:
        config: the virtual cell.
        true_pose: the moving segment's true pose, [x, y, z mm, yaw, pitch, roll deg].
        seed: seeds the noise.
    """
    rng = np.random.default_rng(seed)
    instrument: dict[str, Any] = {"name": config.instrument_name, "accuracy": {
        "fixed_um": config.stated_fixed_um, "per_m_um": config.stated_per_m_um,
        "coverage_factor": config.stated_coverage_factor}}
    if config.write_reference_points:
        refs = {n: tuple(v) for n, v in config.reference_points.items()}
        world = np.array(list(refs.values()), dtype=float).reshape(-1, 3)
        instrument["reference_points"] = _points(config, refs, world, rng)
    else:
        instrument["pose"] = [float(v) for v in config.instrument_pose]
    groups = {}
    for key, pose, nominal in (("mating", config.mating_pose, config.mating_points),
                               ("moving", tuple(true_pose), config.moving_points)):
        world = to_world(pose, np.array(list(nominal.values()), dtype=float).reshape(-1, 3))
        groups[key] = _points(config, nominal, world, rng)
    return {
        "format": FORMAT,
        "instrument": instrument,
        "mating": {"contact_pose": [float(v) for v in config.contact_pose],
                   "points": groups["mating"]},
        "moving": {"points": groups["moving"]},
        "docking": {"standoff_mm": config.standoff_mm, "insertion": config.insertion},
    }


def write_measurement(config: TrackerConfig, true_pose: tuple[float, ...], out: str | Path,
                      seed: int = 0, origin: str | None = None) -> Path:
    """Write the measurement file for a true pose atomically (never half-written).

    Args:
        origin: what made the file, for its first (comment) line; default the pose and seed.
    """
    out = Path(out)
    if origin is None:
        origin = (f"true pose {','.join(f'{v:.10g}' for v in true_pose)}, seed {seed}")
    document = yaml.safe_dump(measure(config, true_pose, seed), sort_keys=False,
                              default_flow_style=None, width=100)
    text = f"# written by the virtual tracker: {origin}\n{document}"
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out


def _parse_pose(text: str) -> tuple[float, ...]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"--true-pose: not numbers: {text!r}") from None
    if len(values) != 6 or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"--true-pose: expected 6 finite numbers {','.join(POSE_AXES)}, "
                          f"got {text!r}")
    return values


def main(argv: list[str] | None = None) -> int:
    """``python -m dockctl.virtual_axes.tracker``: write one measurement file; 2 on bad input."""
    from dockctl.virtual_axes.tracker_config import load_tracker_config

    parser = argparse.ArgumentParser(prog="python -m dockctl.virtual_axes.tracker",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--true-pose", required=True, metavar=",".join(POSE_AXES).upper(),
                        help="true pose of the moving segment, mm and deg")
    parser.add_argument("--out", required=True, metavar="FILE", help="measurement file to write")
    parser.add_argument("--config", metavar="YAML", help="tracker configuration (default: demo)")
    parser.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    args = parser.parse_args(argv)
    try:
        config = load_tracker_config(args.config)
        origin = (f"python -m dockctl.virtual_axes.tracker --true-pose {args.true_pose} "
                  f"--seed {args.seed}" + (f" --config {args.config}" if args.config else ""))
        write_measurement(config, _parse_pose(args.true_pose), args.out, args.seed, origin)
    except ConfigError as err:
        print(f"tracker: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"tracker: cannot write {args.out}: {err.strerror}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
