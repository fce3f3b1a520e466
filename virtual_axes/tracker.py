"""A virtual laser tracker: measurement files from the true pose of the moving segment.

It plays the instrument for tests, benchmarks and the embedded demo: given the true pose of
the moving segment (``--true-pose``, or, with none, where the embedded virtual drives truly
hold it: virtual_axes/segment_truth.py) and, from its configuration (the cell:
virtual_axes/tracker_cell.py), the true pose of the mating segment and of the instrument, it
writes what a tracker would have measured, in the measurement-file format of docs/fitting.md,
with seeded noise ``(noise_um + noise_per_m_um · distance)`` per coordinate, a per-axis scale
error of the instrument and an optional bumped target.

    python -m dockctl.virtual_axes.tracker [--true-pose 500.19,158.33,1220,1.5,1.15,2.3] \\
        --out m.yaml [--config tracker.yaml] [--seed 1]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dockctl.protocol.joints import POSE_AXES
from dockctl.virtual_axes.errors import ConfigError
from dockctl.virtual_axes.segment_truth import read_true_joints
from dockctl.virtual_axes.tracker_cell import (  # noqa: F401 (the tracker's public names)
    DEMO_MATING_POSE,
    TrackerConfig,
    rotation_matrix,
    segment_pose,
    to_world,
)
from dockctl.virtual_axes.tracker_config import load_tracker_config

FORMAT = "dockctl.measurement/1"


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
    parser = argparse.ArgumentParser(prog="python -m dockctl.virtual_axes.tracker",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--true-pose", metavar=",".join(POSE_AXES).upper(),
                        help="true pose of the moving segment, mm and deg (default: where the "
                        "embedded virtual drives of the calling dockctl hold it)")
    parser.add_argument("--out", required=True, metavar="FILE", help="measurement file to write")
    parser.add_argument("--config", metavar="YAML", help="tracker configuration (default: demo)")
    parser.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    args = parser.parse_args(argv)
    try:
        config = load_tracker_config(args.config)
        if args.true_pose is None:
            pose = segment_pose(config, read_true_joints())
            source = "(true pose from the embedded virtual drives)"
        else:
            pose, source = _parse_pose(args.true_pose), f"--true-pose {args.true_pose}"
        origin = (f"python -m dockctl.virtual_axes.tracker {source} --seed {args.seed}"
                  + (f" --config {args.config}" if args.config else ""))
        write_measurement(config, pose, args.out, args.seed, origin)
    except ConfigError as err:
        print(f"tracker: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"tracker: cannot write {args.out}: {err.strerror}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
