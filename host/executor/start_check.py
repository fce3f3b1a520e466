"""Before the start SYNC: the measured joints are one rigid segment, and the stream continues
from them within every joint's limits — otherwise nothing moves.

A joint whose encoder jumped while it was idle (a glitch on a disabled drive is seen by no
drive monitor) reads a position the segment is not at. The pose fitted from such joints is
rigid, its inverse kinematics is not the measured joints, and slot 0 = the measured position
followed by slot 1 = the rigid plan is a step the drives would follow at their maximum speed.
:func:`check_stream_start` refuses that stream (exit 3), naming the joints and how to recover.

The derivative checks are finite differences at the stream period: for a profile sampled from
a trajectory, ``Δ^k q / T^k`` is a weighted mean of ``q^(k)`` over ``k`` periods, so a
profile whose trajectory holds a limit (verified on the ≤ 1 ms grid) holds it here too, and a
step or a kink that the drives would follow shows at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dockctl.host.errors import MotionAborted
from dockctl.host.planning.kinematics import forward
from dockctl.host.planning.mechanism import Mechanism
from dockctl.protocol.joints import JOINT_NAMES, JOINTS

#: How far slot 0 may be from a joint's measured position: two lines of the 10 µm grating (a
#: rigid pose fitted from quantised joints gives them back within about one line), mm; and
#: ten 0.0004° counts for the rotary tables, deg.
START_STEP_MM = 0.02
START_STEP_DEG = 0.004


def per_joint(value_mm: float, value_deg: float) -> np.ndarray:
    """(8,) one value per joint in its own unit: ``value_deg`` for J4/J8, else ``value_mm``."""
    return np.array([value_deg if j.unit == "deg" else value_mm for j in JOINTS])


def worst_joint(deviation: np.ndarray, allowed: np.ndarray) -> int | None:
    """The joint farthest beyond what it is allowed, or None when every joint is within."""
    if (deviation > allowed).any():
        return int(np.argmax(deviation - allowed))
    return None


#: ``START_STEP_MM`` / ``START_STEP_DEG`` per joint.
START_STEP = per_joint(START_STEP_MM, START_STEP_DEG)
#: How far the two roll tables may disagree at rest: they turn one rigid segment, so after
#: homing they read the same within a few counts; ten times the start step, deg.
ROLL_TOLERANCE_DEG = 10 * START_STEP_DEG
#: Rounding head-room on the derivative limits (relative).
LIMIT_HEADROOM = 1e-6
_KINDS = ("velocity", "acceleration", "jerk")
_SUFFIX = ("/s", "/s²", "/s³")


@dataclass(frozen=True)
class StartCheck:
    """What the start check measured (recorded with the stream start).

    Attributes:
        span_error_mm: measured support-point distance minus 2300 mm.
        start_step: per joint, |slot 0 − measured|, mm/deg.
        worst_ratio: largest |Δ^k q / T^k| / limit over k = 1..3 and all joints.
    """

    span_error_mm: float
    start_step: tuple[float, ...]
    worst_ratio: float


def _pairs_of(joints: list[int]) -> str:
    """``J1,J5`` for the pairs the joints belong to (the segment couples them)."""
    wanted = sorted({j for i in joints for j in (i, JOINT_NAMES.index(JOINTS[i].pair))})
    return ",".join(JOINT_NAMES[j] for j in wanted)


def _recover(joints: list[int]) -> str:
    pairs = _pairs_of(joints)
    return f"re-home the pair (dockctl home --joints {pairs}) before any motion"


def check_stream_start(mech: Mechanism, measured: np.ndarray, setpoints: np.ndarray,
                       period_s: float, rigid_tolerance_mm: float) -> StartCheck:
    """Refuse a stream that would not start smoothly from where the joints are measured.

    Args:
        mech: the mechanism (support points, joint limits).
        measured: (8,) the joints' positions from feedback, mm/deg.
        setpoints: (N, 8) the stream as planned, slot 0 the plan's own start.
        period_s: the stream period.
        rigid_tolerance_mm: the rigid-body monitor's tolerance on the support distance.

    Raises:
        MotionAborted: the measured joints are not one rigid segment, slot 0 is not where
            they stand, or the stream's first steps (from rest at the measured position) or
            any later ones break a velocity, acceleration or jerk limit.
    """
    measured = np.asarray(measured, dtype=float)
    sp = np.asarray(setpoints, dtype=float)
    fk = forward(mech, measured)
    span_err = float(fk.span_error_mm)
    span = mech.support_x_mm[1] - mech.support_x_mm[0]
    step = np.abs(sp[0] - measured)
    tol = START_STEP
    if abs(span_err) > rigid_tolerance_mm:
        off = [int(j) for j in np.nonzero(step > tol)[0]] or [0, 4]
        raise MotionAborted(
            f"not starting: the measured joints are no rigid segment (support points "
            f"{span_err:+.2f} mm off their {span:.0f} mm, tolerance {rigid_tolerance_mm:g} mm): "
            f"a joint's position is wrong; {_recover(off)}")
    roll_err = float(np.asarray(fk.roll_mismatch_deg))
    if roll_err > ROLL_TOLERANCE_DEG:
        raise MotionAborted(
            f"not starting: the roll tables J4 and J8 disagree by {roll_err:.3f} deg (they turn "
            f"one rigid segment; tolerance {ROLL_TOLERANCE_DEG:g} deg): a joint's position is "
            f"wrong; {_recover([3])}")
    if (step > tol).any():
        off = [int(j) for j in np.nonzero(step > tol)[0]]
        named = ", ".join(f"{JOINT_NAMES[j]} {step[j]:.3f} {JOINTS[j].unit}" for j in off)
        if abs(span_err) >= 2 * START_STEP_MM:
            why = (f"the paired joints disagree by {span_err:+.3f} mm on the support distance; "
                   f"{_recover(off)}")
        else:
            why = "plan from where the machine stands"
        raise MotionAborted(
            f"not starting: the plan starts away from the measured joints ({named}; tolerance "
            f"{START_STEP_MM:g} mm, {START_STEP_DEG:g} deg): {why}")
    worst = _check_derivatives(mech, measured, sp, period_s, tol)
    return StartCheck(span_err, tuple(float(s) for s in step), worst)


def _check_derivatives(mech: Mechanism, measured: np.ndarray, sp: np.ndarray,
                       period_s: float, tol: np.ndarray) -> float:
    """From rest at the measured position into slot 1 and on: |Δ^k q| / T^k within limits.

    The first velocity may exceed the plan's by slot 0's quantisation step (``tol`` / T); the
    acceleration and jerk are taken from slot 1 on (the quantisation step is not a motion of
    the segment, and its differences would dwarf every limit).
    """
    limits = mech.limits_array()
    worst = 0.0
    first = (sp[1] - measured) / period_s if len(sp) > 1 else np.zeros(8)
    allowed = limits[1] * (1 + LIMIT_HEADROOM) + tol / period_s
    if (np.abs(first) > allowed).any():
        j = int(np.argmax(np.abs(first) - allowed))
        raise MotionAborted(
            f"not starting: the first setpoint moves {JOINT_NAMES[j]} at "
            f"{abs(first[j]):.1f} {JOINTS[j].unit}/s from where it stands (limit "
            f"{limits[1, j]:g} {JOINTS[j].unit}/s): {_recover([j])}")
    d = sp[1:]
    for k in (1, 2, 3):
        d = np.diff(d, axis=0) / period_s
        if not len(d):
            break
        ratio = np.abs(d) / limits[k]
        worst = max(worst, float(ratio.max()))
        if ratio.max() > 1 + LIMIT_HEADROOM:
            slot, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
            raise MotionAborted(
                f"not starting: the stream breaks {JOINT_NAMES[j]}'s {_KINDS[k - 1]} limit "
                f"({abs(d[slot, j]):.3g} vs {limits[k, j]:g} {JOINTS[j].unit}{_SUFFIX[k - 1]} "
                f"at slot {slot + 1})")
    return worst
