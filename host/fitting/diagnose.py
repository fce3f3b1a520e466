"""What is wrong with a group whose rigid fit leaves a residual above tolerance, in one line.

Tried in this order on the group with the largest residual (docs/fitting.md, "Refusals"):

1. **Scale**: a similarity fit (the rigid fit's rotation, then the least-squares scale) leaves
   every residual within tolerance: the measured set is ``s`` times the nominal one. A ratio
   near 1/1000, 1000, 1/25.4 or 25.4 names the likely unit (metres or inches for mm), any
   other is a scale error in ppm (instrument scale, temperature).
2. **Mirror**: the nominals reflected (x -> -x) fit within tolerance: the set is left-handed
   (an axis flipped in an export, or the nominals of the other hand).
3. **One bumped target, named by removal**: every point is left out in turn and the rest
   refitted; the point whose removal leaves the rest within tolerance and most consistent
   with the stated accuracy (the smallest weighted sum of squares, χ² with 3(n-1)-6 degrees
   of freedom) is named, with its distance from the rest's fit. If no single removal leaves
   the rest within tolerance: more than one point is off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dockctl.host.fitting.errors import FitError
from dockctl.host.fitting.rigid import check_geometry, fit_rigid

UNIT_RATIOS = (
    (1e-3, "the measured coordinates look like metres, the nominals like mm"),
    (1e3, "the nominals look like metres, the measured coordinates like mm"),
    (1 / 25.4, "the measured coordinates look like inches, the nominals like mm"),
    (25.4, "the nominals look like inches, the measured coordinates like mm"),
)
RATIO_MATCH = 0.02
"""A scale within 2 % of a unit ratio is named as that unit."""


@dataclass(frozen=True)
class GroupData:
    """One group's fit as the diagnosis sees it: ``target ≈ R source + t``.

    Attributes:
        group: ``reference``, ``mating`` or ``moving``.
        names: the usable points.
        source, target: (N, 3) the fitted side and the side it is fitted onto (reference:
            measured onto world; segments: nominal onto the measured points in the world).
        weights: (N,) 1/σ².
        nominal: (N, 3) the nominal coordinates (for the mirror test).
    """

    group: str
    names: tuple[str, ...]
    source: np.ndarray
    target: np.ndarray
    weights: np.ndarray
    nominal: np.ndarray


def _residuals(src: np.ndarray, dst: np.ndarray, w: np.ndarray) -> np.ndarray:
    t = fit_rigid(src, dst, w)
    return np.linalg.norm(dst - t.apply(src), axis=1)


def _scale(g: GroupData) -> float:
    """The least-squares scale of ``target ≈ s R source + t`` (R of the rigid fit)."""
    w = g.weights / g.weights.sum()
    src = g.source - w @ g.source
    dst = g.target - w @ g.target
    rot = fit_rigid(src, dst, w).rotation
    return float(np.sum(w * np.einsum("ij,ij->i", dst, rot.apply(src)))
                 / np.sum(w * np.einsum("ij,ij->i", src, src)))


def _scale_message(g: GroupData, tolerance_mm: float) -> str | None:
    s = _scale(g)
    if not np.isfinite(s) or s <= 0 or abs(s - 1.0) < 1e-6:
        return None
    measured_over_nominal = 1.0 / s if g.group == "reference" else s
    scaled = _residuals(g.source * s, g.target, g.weights)
    in_nominal_units = scaled if g.group == "reference" else scaled / s
    if in_nominal_units.max() > tolerance_mm:
        return None
    r = measured_over_nominal
    for ratio, words in UNIT_RATIOS:
        if abs(r / ratio - 1.0) < RATIO_MATCH:
            return (f"{g.group} points: the measured set is {r:.4g} times the size of the "
                    f"nominal one: {words}; state the unit or convert")
    return (f"{g.group} points: the measured set is {r:.6g} times the size of the nominal "
            f"one (a scale error of {(r - 1.0) * 1e6:+.0f} ppm: instrument scale or "
            "temperature), which no rigid fit absorbs")


def _mirror_message(g: GroupData, tolerance_mm: float) -> str | None:
    flip = np.array([-1.0, 1.0, 1.0])
    src = g.source * flip if g.group != "reference" else g.source
    dst = g.target if g.group != "reference" else g.target * flip
    if _residuals(src, dst, g.weights).max() > tolerance_mm:
        return None
    return (f"{g.group} points: the measured set is the mirror image of the nominal one (a "
            "reflection fits, no rotation does): a left-handed set, an axis flipped in the "
            "export or the nominals of the other hand")


def _removal_message(g: GroupData, tolerance_mm: float, worst: tuple[str, float]) -> str:
    n = len(g.names)
    best: tuple[float, int, float] | None = None  # (chi2 of the rest, point, its distance)
    for i in range(n):
        keep = np.arange(n) != i
        try:
            check_geometry(g.group, [m for m, k in zip(g.names, keep) if k], g.nominal[keep])
        except FitError:
            continue
        t = fit_rigid(g.source[keep], g.target[keep], g.weights[keep])
        rest = np.linalg.norm(g.target[keep] - t.apply(g.source[keep]), axis=1)
        if rest.max() > tolerance_mm:
            continue
        chi2 = float(np.sum(g.weights[keep] * rest**2))
        off = float(np.linalg.norm(g.target[i] - t.apply(g.source[i])))
        if best is None or chi2 < best[0]:
            best = (chi2, i, off)
    head = (f"largest residual {worst[1]:.3f} mm at {worst[0]}, tolerance {tolerance_mm:g} "
            "mm")
    if best is None:
        return (f"{g.group} points: more than one point is off (no single point's removal "
                f"leaves the rest within tolerance; {head}): re-measure the group")
    _, i, off = best
    return (f"{g.group} point {g.names[i]} is {off:.3f} mm off the fit of the other points "
            f"({head}): a bumped or moved target; re-measure it or leave its measured_mm "
            "out")


def diagnose(g: GroupData, tolerance_mm: float, worst: tuple[str, float]) -> str:
    """The one-line refusal for a group with a residual above tolerance."""
    return (_scale_message(g, tolerance_mm) or _mirror_message(g, tolerance_mm)
            or _removal_message(g, tolerance_mm, worst))
