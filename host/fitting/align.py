"""The measured fine alignment, the measurement command, and the poses of a dock from a fit.

Pure functions for the executor: nothing here opens a bus. ``align`` takes a ``measure()``
callable (a new measurement file, e.g. from :func:`run_measure_command`) and a ``jog(delta)``
callable (a pose jog of the mechanism) and loops: fit, remaining error, jog, until within
tolerance or out of iterations; a correction above the bound is a fault.
"""

from __future__ import annotations

import enum
import logging
import shlex
import subprocess
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from dockctl.host.errors import InputError
from dockctl.host.fitting.errors import AlignmentFault
from dockctl.host.fitting.fit import FitOptions, fit_measurement
from dockctl.host.fitting.measurement import Measurement, load_measurement
from dockctl.host.fitting.results import FitResult, pose_json
from dockctl.host.fitting.rigid import pose_difference
from dockctl.host.planning.kinematics import check_reachable
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.planning.pose import POSE_FIELDS, Pose

logger = logging.getLogger(__name__)

OUT_PLACEHOLDER = "{out}"
POSE_PLACEHOLDER = "{pose}"


@dataclass(frozen=True)
class DockPoses:
    """Where ``dock --goal-from`` goes: the standoff pose, then a straight insertion.

    Attributes:
        standoff_pose: the fitted goal (planned to with the optimiser).
        insertion_pose: the contact pose, reached by a slow insertion along ``axis``.
        axis: unit vector (world) of the insertion; the attitude does not change.
        insertion_mm: the insertion length (the standoff), mm.
    """

    standoff_pose: Pose
    insertion_pose: Pose
    axis: tuple[float, float, float]
    insertion_mm: float


def dock_poses(fit: FitResult, mechanism: Mechanism) -> DockPoses:
    """The standoff and insertion poses of a fit, both checked against every joint's stroke.

    Raises:
        ReachError: either pose needs a joint beyond its stroke (naming the joint).
    """
    check_reachable(mechanism, fit.goal_pose.as_array(), "standoff pose")
    check_reachable(mechanism, fit.contact_pose.as_array(), "insertion pose")
    return DockPoses(fit.goal_pose, fit.contact_pose, fit.insertion_axis, fit.standoff_mm)


def dock_from_measurement(path: str | Path, mechanism: Mechanism,
                          options: FitOptions = FitOptions(),
                          encoder_pose: Pose | None = None) -> tuple[FitResult, DockPoses]:
    """``dock --goal-from FILE`` before any motion: load, fit, and the two poses of the dock.

    Raises:
        ConfigError: a bad measurement file; FitError, ReachError: a refused fit (exit 2).
    """
    fit = fit_measurement(load_measurement(path), mechanism, options, encoder_pose)
    return fit, dock_poses(fit, mechanism)


class AlignTarget(enum.Enum):
    """Which fitted pose the alignment drives the segment to."""

    STANDOFF = "standoff"  # the goal: align before the insertion
    CONTACT = "contact"  # the contact pose: align after it


@dataclass(frozen=True)
class AlignSettings:
    """Tolerances and bounds of the fine alignment (mm, deg).

    Attributes:
        tolerance_mm, tolerance_deg: within both, the alignment is done.
        max_iterations: measurements at most (each may be followed by one jog).
        max_correction_mm, max_correction_deg: a larger correction is a fault, not jogged.
        target: which fitted pose to align to.
        average_target: the mating segment does not move while aligning, so every
            measurement re-measures the same target: aim at the mean of the targets fitted
            so far (its noise falls as 1/sqrt(n)) rather than at the latest alone.
        fit: options of every fit.
    """

    tolerance_mm: float = 0.02
    tolerance_deg: float = 0.005
    max_iterations: int = 3
    max_correction_mm: float = 2.0
    max_correction_deg: float = 0.2
    target: AlignTarget = AlignTarget.STANDOFF
    average_target: bool = True
    fit: FitOptions = FitOptions(trials=0)

    def __post_init__(self) -> None:
        for name in ("tolerance_mm", "tolerance_deg", "max_correction_mm",
                     "max_correction_deg"):
            if not getattr(self, name) > 0.0:
                raise InputError(f"align {name} must be > 0, got {getattr(self, name)}")
        if self.max_iterations < 1:
            raise InputError(f"align max_iterations must be >= 1, got {self.max_iterations}")


@dataclass(frozen=True)
class AlignIteration:
    """One measurement of the alignment.

    Attributes:
        index: 1-based.
        source: the measurement file.
        current_pose, target_pose: fitted now / where it should be.
        correction: target - current per pose component (mm, deg): the jog asked for.
        error_mm, error_deg: |Δxyz| and max |Δangle| of the correction.
        jogged: whether the correction was applied.
        max_residual_mm: the fit's largest point residual.
    """

    index: int
    source: str
    current_pose: Pose
    target_pose: Pose
    correction: tuple[float, ...]
    error_mm: float
    error_deg: float
    jogged: bool
    max_residual_mm: float

    def to_json(self) -> dict:
        """The record as a JSON-ready dict."""
        return {"index": self.index, "source": self.source,
                "current_pose": pose_json(self.current_pose),
                "target_pose": pose_json(self.target_pose),
                "correction": dict(zip(POSE_FIELDS, self.correction)),
                "error_mm": self.error_mm, "error_deg": self.error_deg, "jogged": self.jogged,
                "max_residual_mm": self.max_residual_mm}


@dataclass(frozen=True)
class AlignResult:
    """Every iteration of an alignment and whether it ended within tolerance."""

    iterations: tuple[AlignIteration, ...]
    converged: bool

    def to_json(self) -> dict:
        """The result as a JSON-ready dict."""
        return {"converged": self.converged, "iterations": [i.to_json() for i in self.iterations]}


def _target(fit: FitResult, settings: AlignSettings) -> np.ndarray:
    pose = fit.goal_pose if settings.target is AlignTarget.STANDOFF else fit.contact_pose
    return pose.as_array()


def _iteration(index: int, fit: FitResult, target_pose: np.ndarray) -> AlignIteration:
    target = Pose.from_sequence(target_pose.tolist())
    d = pose_difference(target_pose, fit.current_pose.as_array())
    return AlignIteration(
        index=index, source=fit.source, current_pose=fit.current_pose, target_pose=target,
        correction=tuple(float(v) for v in d), error_mm=float(np.linalg.norm(d[:3])),
        error_deg=float(np.max(np.abs(d[3:]))), jogged=False,
        max_residual_mm=max(r.residual_mm for r in fit.residuals()),
    )


def align(measure: Callable[[], str | Path | Measurement], jog: Callable[[Pose], None],
          mechanism: Mechanism, settings: AlignSettings = AlignSettings(),
          encoder_pose: Callable[[], Pose] | None = None) -> AlignResult:
    """Measure, fit, jog by the remaining error; repeat until within tolerance.

    Args:
        measure: returns a new measurement (a file path or a parsed Measurement).
        jog: applies a relative pose jog; its argument is the correction as a Pose of
            increments (mm, deg), added componentwise to the current pose.
        mechanism: for the reach checks of every fit.
        settings: tolerances, bounds and iteration count.
        encoder_pose: if given, every fit is cross-checked against the encoders' pose.

    Returns:
        Every iteration; ``converged`` if the last one was within tolerance.

    Raises:
        AlignmentFault: a correction above ``max_correction_*`` (nothing jogged), carrying the
            iterations so far.
        FitError, ReachError, ConfigError: a measurement that cannot be fitted.
    """
    records: list[AlignIteration] = []
    targets: list[np.ndarray] = []
    for index in range(1, settings.max_iterations + 1):
        got = measure()
        m = got if isinstance(got, Measurement) else load_measurement(got)
        enc = encoder_pose() if encoder_pose is not None else None
        fit = fit_measurement(m, mechanism, settings.fit, enc)
        targets.append(_target(fit, settings))
        if settings.average_target:  # small spreads: the componentwise mean, angles unwrapped
            target = targets[0] + pose_difference(np.array(targets), targets[0]).mean(axis=0)
        else:
            target = targets[-1]
        it = _iteration(index, fit, target)
        logger.info("align %d: error %.4f mm / %.5f deg", index, it.error_mm, it.error_deg)
        if it.error_mm <= settings.tolerance_mm and it.error_deg <= settings.tolerance_deg:
            records.append(it)
            return AlignResult(tuple(records), converged=True)
        if it.error_mm > settings.max_correction_mm or it.error_deg > settings.max_correction_deg:
            records.append(it)
            raise AlignmentFault(
                f"align iteration {index}: correction {it.error_mm:.3f} mm / "
                f"{it.error_deg:.4f} deg exceeds the bound {settings.max_correction_mm:g} mm / "
                f"{settings.max_correction_deg:g} deg: not jogged", tuple(records))
        if index == settings.max_iterations:  # a last jog nobody measures would be unverified
            records.append(it)
            break
        jog(Pose.from_sequence(it.correction))
        records.append(replace(it, jogged=True))
    return AlignResult(tuple(records), converged=False)


def run_measure_command(command: str, out: str | Path, timeout_s: float = 120.0,
                        pose: Pose | None = None) -> Path:
    """Run an external measurement command that writes one measurement file.

    ``command`` is split like a shell would (``shlex.split``, no shell runs) and every
    ``{out}`` in it is replaced by ``out``; every ``{pose}`` by ``pose`` as ``x,y,z,a,b,g``
    (for the virtual tracker, which needs to be told where the segment is).

    Args:
        command: e.g. ``"tracker-export --target {out}"``.
        out: the file the command must write; must not exist yet.
        timeout_s: the command is killed after this long.
        pose: the value of ``{pose}`` (mm, deg); required if the command contains it.

    Returns:
        ``out``, once the command exited 0 and left a non-empty file there.

    Raises:
        InputError: no ``{out}`` in the command, ``{pose}`` without a pose, unparseable
            quoting, ``out`` already exists, or the program is not found.
        AlignmentFault: the command failed, timed out or wrote nothing.
    """
    out = Path(out)
    try:
        argv = shlex.split(command)
    except ValueError as err:
        raise InputError(f"--measure: cannot split {command!r}: {err}") from None
    if not argv or not any(OUT_PLACEHOLDER in a for a in argv):
        raise InputError(f"--measure: the command must contain {OUT_PLACEHOLDER} "
                         f"(where it writes the measurement), got {command!r}")
    if out.exists():
        raise InputError(f"--measure: {out} already exists; refusing to mistake it for new data")
    if pose is None and any(POSE_PLACEHOLDER in a for a in argv):
        raise InputError(f"--measure: {POSE_PLACEHOLDER} in {command!r} but no pose to give it")
    pose_text = "" if pose is None else ",".join(f"{v:.6f}" for v in pose.as_array())
    argv = [a.replace(OUT_PLACEHOLDER, str(out)).replace(POSE_PLACEHOLDER, pose_text)
            for a in argv]
    try:
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s,
                              check=False, stdin=subprocess.DEVNULL)
    except FileNotFoundError:
        raise InputError(f"--measure: program not found: {argv[0]!r}") from None
    except subprocess.TimeoutExpired:
        raise AlignmentFault(f"measurement command timed out after {timeout_s:g} s: "
                             f"{shlex.join(argv)}") from None
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise AlignmentFault(f"measurement command exited {proc.returncode}: {last}")
    if not out.is_file() or out.stat().st_size == 0:
        raise AlignmentFault(f"measurement command exited 0 but wrote nothing to {out}")
    return out
