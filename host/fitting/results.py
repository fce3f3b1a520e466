"""Results of a position fit: frozen dataclasses with a ``to_json()`` dict (mm, degrees)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from dockctl.host.fitting.reliability import ALPHA, POWER, Detectability, delta0
from dockctl.host.planning.pose import POSE_FIELDS, Pose


def pose_json(pose: Pose | tuple[float, ...] | None) -> dict[str, float] | None:
    """A pose (or six pose numbers) as a dict keyed by the pose field names; None stays None."""
    if pose is None:
        return None
    values = pose.as_array().tolist() if isinstance(pose, Pose) else list(pose)
    return dict(zip(POSE_FIELDS, values))


def _sigma_json(sigma: tuple[float, ...]) -> dict[str, float | None]:
    """1 sigma per pose field; None where no Monte Carlo was run (JSON has no NaN)."""
    return {n: None if math.isnan(v) else v for n, v in zip(POSE_FIELDS, sigma)}


@dataclass(frozen=True)
class PointResidual:
    """How far one measured target lies from its fitted nominal position.

    Attributes:
        group: ``reference``, ``mating`` or ``moving``.
        name: the target's name.
        residual_mm: |measured - fitted nominal|, mm (world frame).
        delta_mm: measured - fitted nominal, (x, y, z) mm in the world frame.
        instrument_delta_mm: the same vector in the instrument's frame (the axes the
            tracker measured along).
        group_delta_mm: the same vector in the group's own frame (the segment's; for the
            reference points the world frame, their own).
    """

    group: str
    name: str
    residual_mm: float
    delta_mm: tuple[float, float, float]
    instrument_delta_mm: tuple[float, float, float] | None = None
    group_delta_mm: tuple[float, float, float] | None = None

    def to_json(self) -> dict:
        """The residual as a JSON-ready dict."""
        def vec(v: tuple[float, ...] | None) -> list[float] | None:
            return None if v is None else list(v)
        return {"group": self.group, "name": self.name, "residual_mm": self.residual_mm,
                "delta_mm": list(self.delta_mm),
                "instrument_delta_mm": vec(self.instrument_delta_mm),
                "group_delta_mm": vec(self.group_delta_mm)}


@dataclass(frozen=True)
class GroupFit:
    """The rigid fit of one group of targets.

    Attributes:
        group: ``reference``, ``mating`` or ``moving``.
        pose: the group's frame in the world frame (for ``reference``: the instrument frame),
            six numbers [x, y, z mm, yaw, pitch, roll deg]: an instrument frame may be
            pitched ±90°, which a segment Pose refuses as singular.
        residuals: one per usable point.
        rms_mm, max_mm: RMS and largest residual, mm.
        unused: names of the points that were not measured.
    """

    group: str
    pose: tuple[float, ...]
    residuals: tuple[PointResidual, ...]
    rms_mm: float
    max_mm: float
    unused: tuple[str, ...]

    def to_json(self) -> dict:
        """The group fit as a JSON-ready dict."""
        return {"pose": pose_json(self.pose), "rms_mm": self.rms_mm, "max_mm": self.max_mm,
                "points": [r.to_json() for r in self.residuals], "unused": list(self.unused)}


@dataclass(frozen=True)
class FitResult:
    """Everything ``dockctl fit`` computes from one measurement file.

    Attributes:
        source: the measurement file.
        instrument_pose: the instrument frame in the world frame (given or fitted).
        reference: the instrument-frame fit, None when the file gave the transform.
        mating, moving: the two segments' fits.
        current_pose: the moving segment's pose now (our pose convention).
        contact_pose: the pose that puts the moving interface onto the mating one.
        goal_pose: the contact pose backed off by the standoff along the segment axis.
        standoff_mm: that distance, mm.
        insertion_axis: unit vector (world) the segment travels from goal to contact.
        goal_sigma, current_sigma: Monte Carlo 1 sigma per pose component (mm, deg).
        trials, seed: the Monte Carlo's size and seed.
        seed_from_content: the seed was derived from the measurement's content (not given).
        detectability: every target's minimal detectable bias and its effect on the goal.
        docking_tolerance_mm, docking_tolerance_deg: what a goal shift is compared with.
        encoder_pose: the encoders' pose it was checked against, if any.
        encoder_difference_mm, encoder_difference_deg: |Δxyz| and max |Δangle| to it.
    """

    source: str
    instrument_pose: tuple[float, ...]
    reference: GroupFit | None
    mating: GroupFit
    moving: GroupFit
    current_pose: Pose
    contact_pose: Pose
    goal_pose: Pose
    standoff_mm: float
    insertion_axis: tuple[float, float, float]
    goal_sigma: tuple[float, ...]
    current_sigma: tuple[float, ...]
    trials: int
    seed: int
    seed_from_content: bool = False
    detectability: tuple[Detectability, ...] = ()
    docking_tolerance_mm: float = 0.05
    docking_tolerance_deg: float = 0.01
    encoder_pose: Pose | None = None
    encoder_difference_mm: float | None = None
    encoder_difference_deg: float | None = None

    def residuals(self) -> tuple[PointResidual, ...]:
        """Every usable point's residual, all groups."""
        groups = [g for g in (self.reference, self.mating, self.moving) if g is not None]
        return tuple(r for g in groups for r in g.residuals)

    def to_json(self) -> dict:
        """The whole result as a JSON-ready dict (what ``dockctl fit --json`` prints)."""
        return {
            "source": self.source,
            "current_pose": pose_json(self.current_pose),
            "goal_pose": pose_json(self.goal_pose),
            "contact_pose": pose_json(self.contact_pose),
            "standoff_mm": self.standoff_mm,
            "insertion_axis": list(self.insertion_axis),
            "goal_sigma": _sigma_json(self.goal_sigma),
            "current_sigma": _sigma_json(self.current_sigma),
            "monte_carlo": {"trials": self.trials, "seed": self.seed,
                            "seed_from": "content" if self.seed_from_content else "given"},
            "detectability": {
                "alpha": ALPHA, "power": POWER, "delta0": delta0(),
                "docking_tolerance_mm": self.docking_tolerance_mm,
                "docking_tolerance_deg": self.docking_tolerance_deg,
                "targets": [d.to_json() for d in self.detectability]},
            "instrument_pose": pose_json(self.instrument_pose),
            "reference": None if self.reference is None else self.reference.to_json(),
            "mating": self.mating.to_json(),
            "moving": self.moving.to_json(),
            "encoder_pose": pose_json(self.encoder_pose),
            "encoder_difference_mm": self.encoder_difference_mm,
            "encoder_difference_deg": self.encoder_difference_deg,
        }
