"""The position fit: current pose, docking goal, residuals and Monte Carlo 1 sigma.

Chain (docs/fitting.md): instrument frame (given, or fitted to reference points) -> every
measured target into the world frame -> a rigid fit of the mating segment and of the moving
segment -> contact pose = mating frame ∘ contact_pose -> goal = contact backed off by the
standoff along the segment axis. Each fit is a weighted least-squares rigid fit (weights
1/sigma² from the stated accuracy).
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass

import numpy as np
from dockctl.host.fitting import defaults
from dockctl.host.fitting.diagnose import GroupData, diagnose
from dockctl.host.fitting.errors import FitError
from dockctl.host.fitting.measurement import Measurement, Point
from dockctl.host.fitting.reliability import Detectability, detectability
from dockctl.host.fitting.results import FitResult, GroupFit, PointResidual
from dockctl.host.fitting.rigid import Transform, check_geometry, fit_rigid, pose_difference
from dockctl.host.planning.kinematics import check_reachable
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.planning.pose import Pose

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class FitOptions:
    """Tolerances and Monte Carlo settings of a fit.

    Attributes:
        residual_tolerance_mm: a target farther than this from its fitted position is refused.
        encoder_tolerance_mm, encoder_tolerance_deg: largest |Δxyz| and |Δangle| between the
            fitted current pose and the encoders' pose.
        trials: Monte Carlo trials for the 1 sigma (0: no uncertainty computed).
        seed: the Monte Carlo's random seed; None: derived from the measurement's content
            (:func:`content_seed`), so a file always gives the same σ and two files are not
            drawn from the same noise.
        docking_tolerance_mm, docking_tolerance_deg: a target whose undetectable bump moves
            the goal by more than this is flagged (configs/machine.yaml ``final_pose_*``).
    """

    residual_tolerance_mm: float = defaults.RESIDUAL_TOLERANCE_MM
    encoder_tolerance_mm: float = defaults.ENCODER_TOLERANCE_MM
    encoder_tolerance_deg: float = defaults.ENCODER_TOLERANCE_DEG
    trials: int = 200
    seed: int | None = None
    docking_tolerance_mm: float = 0.05
    docking_tolerance_deg: float = 0.01


@dataclass(frozen=True)
class _Group:
    """The usable points of one group as arrays."""

    name: str
    names: tuple[str, ...]
    nominal_mm: np.ndarray
    measured_mm: np.ndarray
    unused: tuple[str, ...]


@dataclass(frozen=True)
class _Solution:
    instrument: Transform
    mating: Transform
    moving: Transform
    contact: Transform
    goal: Transform


def _group(name: str, points: tuple[Point, ...]) -> _Group:
    usable = [p for p in points if p.measured_mm is not None]
    return _Group(
        name=name,
        names=tuple(p.name for p in usable),
        nominal_mm=np.array([p.nominal_mm for p in usable], dtype=float).reshape(-1, 3),
        measured_mm=np.array([p.measured_mm for p in usable], dtype=float).reshape(-1, 3),
        unused=tuple(p.name for p in points if p.measured_mm is None),
    )


def _solve(m: Measurement, groups: dict[str, _Group], measured: dict[str, np.ndarray],
           weights: dict[str, np.ndarray]) -> _Solution:
    if m.instrument_pose is not None:
        instrument = Transform.from_pose(m.instrument_pose)
    else:  # world nominal ≈ T_instrument(measured): the measured side is the one located
        ref = groups["reference"]
        instrument = fit_rigid(measured["reference"], ref.nominal_mm, weights["reference"])
    fits = {}
    for name in ("mating", "moving"):
        world = instrument.apply(measured[name])
        fits[name] = fit_rigid(groups[name].nominal_mm, world, weights[name])
    contact = fits["mating"].compose(Transform.from_pose(m.contact_pose))
    back_mm = m.insertion.sign * m.standoff_mm * contact.axis()
    goal = Transform(contact.rotation, contact.translation_mm - back_mm)
    return _Solution(instrument, fits["mating"], fits["moving"], contact, goal)


def _residuals(group: _Group, sol: _Solution) -> np.ndarray:
    """measured - fitted nominal, world frame, (N, 3)."""
    if group.name == "reference":
        return sol.instrument.apply(group.measured_mm) - group.nominal_mm
    fitted = sol.mating if group.name == "mating" else sol.moving
    return sol.instrument.apply(group.measured_mm) - fitted.apply(group.nominal_mm)


def _group_fit(group: _Group, sol: _Solution) -> GroupFit:
    delta = _residuals(group, sol)
    norms = np.linalg.norm(delta, axis=1)
    pose = {"reference": sol.instrument, "mating": sol.mating, "moving": sol.moving}[group.name]
    in_instrument = sol.instrument.rotation.inv().apply(delta)
    in_group = delta if group.name == "reference" else pose.rotation.inv().apply(delta)
    return GroupFit(
        group=group.name,
        pose=tuple(float(v) for v in pose.pose_array()),
        residuals=tuple(PointResidual(group.name, n, float(r), _xyz(d), _xyz(di), _xyz(dg))
                        for n, r, d, di, dg in zip(group.names, norms, delta, in_instrument,
                                                   in_group)),
        rms_mm=float(np.sqrt(np.mean(norms**2))),
        max_mm=float(norms.max()),
        unused=group.unused,
    )


def _xyz(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def content_seed(m: Measurement) -> int:
    """A u32 Monte Carlo seed from everything the fit reads of the measurement (not its
    file name): the same content gives the same seed, other content another one."""
    content = repr((m.instrument, m.accuracy, m.instrument_pose, m.reference_points,
                    m.mating_points, m.contact_pose.as_array().tolist(), m.moving_points,
                    m.standoff_mm, m.insertion.value))
    return int.from_bytes(hashlib.sha256(content.encode()).digest()[:4], "big")


def _reliability(m: Measurement, groups: dict[str, _Group], weights: dict[str, np.ndarray],
                 sigmas: dict[str, np.ndarray], sol: _Solution,
                 options: FitOptions) -> tuple[Detectability, ...]:
    """Every target's minimal detectable bias and its effect on the goal (reliability.py)."""
    goal0 = sol.goal.pose_array()
    measured = {name: g.measured_mm for name, g in groups.items()}
    out: list[Detectability] = []
    for name, g in groups.items():
        def shift(i: int, j: int, bias_mm: float, name: str = name) -> np.ndarray:
            bumped = dict(measured)
            bumped[name] = measured[name].copy()
            bumped[name][i, j] += bias_mm
            return pose_difference(_solve(m, groups, bumped, weights).goal.pose_array(), goal0)

        out += detectability(name, g.names, g.measured_mm, sigmas[name], shift,
                             (options.docking_tolerance_mm, options.docking_tolerance_deg))
    return tuple(out)


def _diagnosis_data(group: _Group, sol: _Solution, weights: np.ndarray) -> GroupData:
    if group.name == "reference":  # the instrument frame: measured onto world
        return GroupData(group.name, group.names, group.measured_mm, group.nominal_mm,
                         weights, group.nominal_mm)
    return GroupData(group.name, group.names, group.nominal_mm,
                     sol.instrument.apply(group.measured_mm), weights, group.nominal_mm)


def _check_residuals(groups: dict[str, _Group], fits: list[GroupFit], sol: _Solution,
                     weights: dict[str, np.ndarray], tolerance_mm: float) -> None:
    worst = max((r for g in fits for r in g.residuals), key=lambda r: r.residual_mm)
    if worst.residual_mm <= tolerance_mm:
        return
    data = _diagnosis_data(groups[worst.group], sol, weights[worst.group])
    raise FitError(diagnose(data, tolerance_mm, (worst.name, worst.residual_mm)))


def check_encoder_pose(current: Pose, encoder: Pose, tolerance_mm: float,
                       tolerance_deg: float) -> tuple[float, float]:
    """A fitted current pose against the encoders' pose: (|Δxyz| mm, max |Δangle| deg).

    Raises:
        FitError: beyond ``tolerance_mm`` or ``tolerance_deg``, naming both poses.
    """
    d = pose_difference(current.as_array(), encoder.as_array())
    d_mm = float(np.linalg.norm(d[:3]))
    d_deg = float(np.max(np.abs(d[3:])))
    if d_mm > tolerance_mm or d_deg > tolerance_deg:
        raise FitError(
            f"the fitted current pose {current} disagrees with the encoder pose {encoder}: "
            f"{d_mm:.3f} mm / {d_deg:.4f} deg apart (tolerance {tolerance_mm:g}"
            f" mm / {tolerance_deg:g} deg)")
    return d_mm, d_deg


def _monte_carlo(m: Measurement, groups: dict[str, _Group], weights: dict[str, np.ndarray],
                 sigmas: dict[str, np.ndarray], sol: _Solution,
                 options: FitOptions, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """1 sigma per pose component of the goal and of the current pose, (6,) each."""
    if options.trials < 2:
        return np.full(6, np.nan), np.full(6, np.nan)
    rng = np.random.default_rng(seed)
    goal0, current0 = sol.goal.pose_array(), sol.moving.pose_array()
    goals = np.empty((options.trials, 6))
    currents = np.empty((options.trials, 6))
    for k in range(options.trials):
        noisy = {name: g.measured_mm + rng.standard_normal(g.measured_mm.shape)
                 * sigmas[name][:, None] for name, g in groups.items()}
        trial = _solve(m, groups, noisy, weights)
        goals[k] = pose_difference(trial.goal.pose_array(), goal0)
        currents[k] = pose_difference(trial.moving.pose_array(), current0)
    return goals.std(axis=0, ddof=1), currents.std(axis=0, ddof=1)


def fit_measurement(m: Measurement, mechanism: Mechanism, options: FitOptions = FitOptions(),
                    encoder_pose: Pose | None = None) -> FitResult:
    """Fit a measurement: current pose, goal pose, residuals and their uncertainty.

    Args:
        m: the parsed measurement file.
        mechanism: the platform whose strokes the goal and contact poses must be within.
        options: tolerances and Monte Carlo settings.
        encoder_pose: the encoders' forward kinematics now, to cross-check the fitted pose.

    Returns:
        The FitResult (mm, degrees, world frame).

    Raises:
        FitError: fewer than 3 usable points in a group, coincident or (nearly) collinear
            points, a residual above tolerance (naming the worst point), a fitted current pose
            more than the tolerance away from ``encoder_pose`` (naming both).
        ReachError: the goal or contact pose needs a joint beyond its stroke (naming it).
    """
    groups = {"mating": _group("mating", m.mating_points),
              "moving": _group("moving", m.moving_points)}
    if m.instrument_pose is None:
        groups = {"reference": _group("reference", m.reference_points), **groups}
    for name, g in groups.items():
        check_geometry(f"{name} points", g.names, g.nominal_mm)
    sigmas = {name: m.accuracy.sigma_mm(g.measured_mm) for name, g in groups.items()}
    weights = {name: 1.0 / s**2 for name, s in sigmas.items()}
    measured = {name: g.measured_mm for name, g in groups.items()}
    sol = _solve(m, groups, measured, weights)
    fits = [_group_fit(g, sol) for g in groups.values()]
    _check_residuals(groups, fits, sol, weights, options.residual_tolerance_mm)
    goal, contact, current = sol.goal.pose(), sol.contact.pose(), sol.moving.pose()
    check_reachable(mechanism, goal.as_array(), "fitted goal pose")
    check_reachable(mechanism, contact.as_array(), "fitted contact pose")
    diff = (None, None) if encoder_pose is None else check_encoder_pose(
        current, encoder_pose, options.encoder_tolerance_mm, options.encoder_tolerance_deg)
    seed = content_seed(m) if options.seed is None else options.seed
    goal_sigma, current_sigma = _monte_carlo(m, groups, weights, sigmas, sol, options, seed)
    reliability = _reliability(m, groups, weights, sigmas, sol, options)
    logger.info("fit %s: goal %s, current %s", m.source, goal, current)
    by_name = {g.group: g for g in fits}
    axis = m.insertion.sign * sol.contact.axis()
    return FitResult(
        source=m.source, instrument_pose=tuple(float(v) for v in sol.instrument.pose_array()),
        reference=by_name.get("reference"), mating=by_name["mating"], moving=by_name["moving"],
        current_pose=current, contact_pose=contact, goal_pose=goal, standoff_mm=m.standoff_mm,
        insertion_axis=tuple(float(v) for v in axis),
        goal_sigma=tuple(float(v) for v in goal_sigma),
        current_sigma=tuple(float(v) for v in current_sigma),
        trials=options.trials, seed=seed, seed_from_content=options.seed is None,
        detectability=reliability, docking_tolerance_mm=options.docking_tolerance_mm,
        docking_tolerance_deg=options.docking_tolerance_deg, encoder_pose=encoder_pose,
        encoder_difference_mm=diff[0], encoder_difference_deg=diff[1],
    )
