"""Inverse and forward kinematics of the dual 2-PPPR mechanism, vectorised over poses.

Model (docs/kinematics.md): the segment rests on two support points on its axis, at
``r_i = (x_i, 0, 0)`` in the segment frame (x_1 = -1150, x_2 = +1150 mm by default). In the world
frame ``q_i = R r_i + T = T + x_i u`` with ``u = R e_x = (cos yaw cos pitch, sin yaw cos pitch,
-sin pitch)`` and ``R = Rz(yaw) Ry(pitch) Rx(roll)``. Stage i's three linear joints are the
displacement of its support point from where it is at the zero pose; its roll joint is
``roll - roll_zero`` (J4 and J8 both).

Arrays: poses ``(..., 6)`` as [x, y, z mm, yaw, pitch, roll deg]; joints ``(..., 8)`` as J1..J8 in mm
(J4/J8 in deg). Radians only inside, in names ending ``_rad``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dockctl.host.errors import ReachError
from dockctl.host.planning.mechanism import Mechanism
from dockctl.protocol.joints import JOINT_NAMES

DEG = np.pi / 180.0


@dataclass(frozen=True)
class ForwardResult:
    """Forward kinematics of joint vectors.

    Attributes:
        poses: (..., 6) pose, mm and deg.
        span_error_mm: (...,) measured support-point distance minus the mechanism's.
        roll_mismatch_deg: (...,) |J4 - J8|.
    """

    poses: np.ndarray
    span_error_mm: np.ndarray
    roll_mismatch_deg: np.ndarray

    @property
    def residual(self) -> np.ndarray:
        """Combined consistency residual max(|span error| mm, roll mismatch deg), (...,)."""
        return np.maximum(np.abs(self.span_error_mm), self.roll_mismatch_deg)


def _axis_direction(yaw_rad: np.ndarray, pitch_rad: np.ndarray) -> np.ndarray:
    """u = R e_x, shape (..., 3)."""
    cp = np.cos(pitch_rad)
    return np.stack([np.cos(yaw_rad) * cp, np.sin(yaw_rad) * cp, -np.sin(pitch_rad)], axis=-1)


def zero_support_points_mm(mech: Mechanism) -> np.ndarray:
    """Support points at the zero pose, world frame, shape (2, 3) mm."""
    z = mech.zero_pose.as_array()
    u = _axis_direction(z[3] * DEG, z[4] * DEG)
    return np.stack([z[:3] + x * u for x in mech.support_x_mm])


def inverse(mech: Mechanism, poses: np.ndarray) -> np.ndarray:
    """Joint values for poses.

    Args:
        mech: the mechanism.
        poses: (..., 6) [x, y, z mm, yaw, pitch, roll deg].

    Returns:
        (..., 8) joints J1..J8 (mm, J4/J8 deg), zero at the zero pose. No stroke check: see
        :func:`check_reachable`.
    """
    poses = np.asarray(poses, dtype=float)
    u = _axis_direction(poses[..., 3] * DEG, poses[..., 4] * DEG)
    q0 = zero_support_points_mm(mech)
    roll = poses[..., 5:6] - mech.zero_pose.roll_deg
    parts = []
    for i, x in enumerate(mech.support_x_mm):
        parts += [poses[..., :3] + x * u - q0[i], roll]
    return np.concatenate(parts, axis=-1)


def forward(mech: Mechanism, joints: np.ndarray) -> ForwardResult:
    """Pose from joint values (8 joints over-determine the 6 DOF).

    The axis direction comes from the two support points, the centre from their mean (exact
    for any support positions on the axis), the roll from the mean of J4 and J8.

    Args:
        mech: the mechanism.
        joints: (..., 8) J1..J8 (mm, J4/J8 deg).

    Returns:
        Poses and the consistency residuals (support distance error, |J4 - J8|).
    """
    joints = np.asarray(joints, dtype=float)
    q0 = zero_support_points_mm(mech)
    p1 = q0[0] + joints[..., 0:3]
    p2 = q0[1] + joints[..., 4:7]
    d = p2 - p1
    dist = np.linalg.norm(d, axis=-1)
    span = mech.support_x_mm[1] - mech.support_x_mm[0]
    u = d / dist[..., None]
    x1, x2 = mech.support_x_mm
    centre = 0.5 * (p1 + p2) - 0.5 * (x1 + x2) * u
    yaw_rad = np.arctan2(u[..., 1], u[..., 0])
    pitch_rad = np.arctan2(-u[..., 2], np.hypot(u[..., 0], u[..., 1]))
    roll_deg = mech.zero_pose.roll_deg + 0.5 * (joints[..., 3] + joints[..., 7])
    poses = np.concatenate(
        [centre, (yaw_rad / DEG)[..., None], (pitch_rad / DEG)[..., None], roll_deg[..., None]],
        axis=-1,
    )
    return ForwardResult(
        poses=poses,
        span_error_mm=dist - span,
        roll_mismatch_deg=np.abs(joints[..., 3] - joints[..., 7]),
    )


def jacobian(mech: Mechanism, poses: np.ndarray) -> np.ndarray:
    """The IK Jacobian d(joints)/d(pose), shape (..., 8, 6).

    Units: mm/mm for translation columns, mm/deg for the yaw and pitch columns of linear joints,
    deg/deg for the roll column of J4/J8.
    """
    poses = np.asarray(poses, dtype=float)
    a_rad = poses[..., 3] * DEG
    b_rad = poses[..., 4] * DEG
    sa, ca, sb, cb = np.sin(a_rad), np.cos(a_rad), np.sin(b_rad), np.cos(b_rad)
    du_da = np.stack([-sa * cb, ca * cb, np.zeros_like(sa)], axis=-1) * DEG
    du_db = np.stack([-ca * sb, -sa * sb, -cb], axis=-1) * DEG
    jac = np.zeros(poses.shape[:-1] + (8, 6))
    for i, x in enumerate(mech.support_x_mm):
        rows = slice(4 * i, 4 * i + 3)
        jac[..., rows, 0:3] = np.eye(3)
        jac[..., rows, 3] = x * du_da
        jac[..., rows, 4] = x * du_db
        jac[..., 4 * i + 3, 5] = 1.0
    return jac


def scaled_jacobian(
    mech: Mechanism, poses: np.ndarray, length_mm: float | None = None
) -> np.ndarray:
    """The Jacobian with angles made commensurate with lengths, (..., 8, 6), dimensionless.

    Angles (pose yaw, pitch, roll and joints J4, J8) are expressed as arc lengths ``length_mm · angle_rad``
    (default length: the half-span L, 1150 mm), so every entry is mm/mm.
    """
    length = mech.half_span_mm if length_mm is None else float(length_mm)
    jac = jacobian(mech, poses).copy()
    jac[..., :, 3:6] /= length * DEG  # d/d(angle_deg) -> d/d(L angle_rad)
    jac[..., [3, 7], :] *= length * DEG  # J4/J8 in deg -> L * rad
    return jac


def condition_number(
    mech: Mechanism, poses: np.ndarray, length_mm: float | None = None
) -> np.ndarray:
    """2-norm condition number of :func:`scaled_jacobian`, shape (...,).

    For support points at ±L and length_mm = L this is exactly 1/cos(pitch) (docs/planner.md).
    """
    s = np.linalg.svd(scaled_jacobian(mech, poses, length_mm), compute_uv=False)
    return s[..., 0] / s[..., -1]


def worst_stroke_excess(mech: Mechanism, joints: np.ndarray) -> tuple[int, int, float] | None:
    """The worst stroke overrun among joint arrays (..., 8), or None if all are inside.

    Returns:
        (flat sample index, joint index, needed value) of the largest |q|/half_stroke > 1.
    """
    joints = np.asarray(joints, dtype=float).reshape(-1, 8)
    half = np.array([j.half_stroke for j in mech.joints])
    ratio = np.abs(joints) / half
    flat = int(np.argmax(ratio))
    sample, joint = divmod(flat, 8)
    if ratio[sample, joint] <= 1.0:
        return None
    return sample, joint, float(joints[sample, joint])


def reach_message(mech: Mechanism, joint: int, value: float) -> str:
    """The one-line refusal, e.g. ``J7 would need -127.2 mm, stroke is ±50 mm``."""
    spec = mech.joints[joint]
    return (
        f"{JOINT_NAMES[joint]} would need {value:+.1f} {spec.unit}, "
        f"stroke is ±{spec.half_stroke:g} {spec.unit}"
    )


def check_reachable(mech: Mechanism, poses: np.ndarray, what: str = "") -> np.ndarray:
    """Joint values of poses, refusing any pose that needs a joint beyond its stroke.

    Args:
        mech: the mechanism.
        poses: (..., 6) poses, mm and deg.
        what: optional context appended to the message, e.g. ``"goal pose"``.

    Returns:
        The joints (..., 8).

    Raises:
        ReachError: one line naming the joint, the value it would need and its stroke.
    """
    joints = inverse(mech, poses)
    worst = worst_stroke_excess(mech, joints)
    if worst is not None:
        message = reach_message(mech, worst[1], worst[2])
        raise ReachError(f"{message} ({what})" if what else message)
    return joints


def check_move_reachable(mech: Mechanism, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Joints of a start and a goal pose (2, 8), refusing the worse stroke overrun of the two.

    Raises:
        ReachError: naming the joint, the value it would need, its stroke and which pose.
    """
    joints = inverse(mech, np.stack([np.asarray(start, float), np.asarray(goal, float)]))
    worst = worst_stroke_excess(mech, joints)
    if worst is not None:
        which = ("start pose", "goal pose")[worst[0]]
        raise ReachError(f"{reach_message(mech, worst[1], worst[2])} ({which})")
    return joints


def travel_mm_deg(mech: Mechanism, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Joint travel goal - start (8,), mm/deg; independent of the zero pose.

    A joint whose |travel| exceeds its full stroke (2 · half_stroke) cannot make the move from
    any zero pose.
    """
    q = inverse(mech, np.stack([np.asarray(start, float), np.asarray(goal, float)]))
    return q[1] - q[0]


def inverse_jets(mech: Mechanism, pose_jets: tuple[np.ndarray, ...]) -> list[np.ndarray]:
    """Joint values and time derivatives up to jerk, through the nonlinear IK.

    The pose and its first three time derivatives are pushed through sin, cos and products as
    truncated Taylor jets (exact, no finite differences).

    Args:
        mech: the mechanism.
        pose_jets: four arrays (..., 6): pose (mm, deg) and its 1st-3rd time derivatives
            (mm/s^k, deg/s^k).

    Returns:
        Four arrays (..., 8): joints and their 1st-3rd derivatives (mm/s^k, J4/J8 deg/s^k).
    """
    cols = [[pk[..., d] for d in range(6)] for pk in pose_jets]
    return [np.stack(q, axis=-1) for q in joint_jet_columns(mech, cols)]


def joint_jet_columns(mech: Mechanism, pose_cols: list[list[np.ndarray]]) -> list[list[np.ndarray]]:
    """:func:`inverse_jets` on per-coordinate arrays (the evaluator's layout, no stacking).

    Args:
        mech: the mechanism.
        pose_cols: pose_cols[k][d] is the k-th time derivative of pose coordinate d (any shape,
            all alike), mm and deg per s^k.

    Returns:
        out[k][j]: k-th derivative of joint j (J4 and J8 are the same array).
    """
    a = [pk[3] * DEG for pk in pose_cols]
    b = [pk[4] * DEG for pk in pose_cols]
    sa, ca = _sincos_jet(a)
    sb, cb = _sincos_jet(b)
    u = (_mul_jet(ca, cb), _mul_jet(sa, cb), tuple(-v for v in sb))
    q0 = zero_support_points_mm(mech)
    out = []
    for k in range(4):
        pk = pose_cols[k]
        roll = pk[5] - mech.zero_pose.roll_deg if k == 0 else pk[5]
        cols: list[np.ndarray] = []
        for i, x in enumerate(mech.support_x_mm):
            for d in range(3):
                col = pk[d] + x * u[d][k]
                cols.append(col - q0[i, d] if k == 0 else col)
            cols.append(roll)
        out.append(cols)
    return out


def joint_jets_packed(mech: Mechanism, pose_cols: list[np.ndarray]) -> np.ndarray:
    """The evaluator's fast path of :func:`joint_jet_columns`: one packed array, J8 left out.

    Args:
        mech: the mechanism.
        pose_cols: four arrays (6, ...): pose coordinate d's k-th time derivative in
            pose_cols[k][d] (mm, deg per s^k).

    Returns:
        (4, 7, ...) array: order k, joint J1..J7 (J8 equals J4, the roll).
    """
    a = [pk[3] * DEG for pk in pose_cols]
    b = [pk[4] * DEG for pk in pose_cols]
    sa, ca = _sincos_jet(a)
    sb, cb = _sincos_jet(b)
    u = (_mul_jet(ca, cb), _mul_jet(sa, cb), sb)  # u_z = -sin(pitch): sign folded into x below
    q0 = zero_support_points_mm(mech)
    shape = pose_cols[0].shape[1:]
    out = np.empty((4, 7) + shape)
    for k in range(4):
        pk = pose_cols[k]
        for i, x in enumerate(mech.support_x_mm):
            for d in range(3):
                dst = out[k, 4 * i + d]
                np.multiply(u[d][k], -x if d == 2 else x, out=dst)
                dst += pk[d]
                if k == 0:
                    dst -= q0[i, d]
        if k == 0:
            np.subtract(pk[5], mech.zero_pose.roll_deg, out=out[0, 3])
        else:
            out[k, 3] = pk[5]
    return out


def _sincos_jet(t: tuple[np.ndarray, ...]) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """Jets of sin θ(t) and cos θ(t) from the jet of θ (rad, rad/s^k)."""
    t0, t1, t2, t3 = t
    s, c = np.sin(t0), np.cos(t0)
    t1sq = t1 * t1
    s_jet = (s, c * t1, c * t2 - s * t1sq, c * (t3 - t1sq * t1) - 3.0 * s * t1 * t2)
    c_jet = (c, -s * t1, -s * t2 - c * t1sq, -s * (t3 - t1sq * t1) - 3.0 * c * t1 * t2)
    return s_jet, c_jet


def _mul_jet(f: tuple[np.ndarray, ...], g: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Jet of the product f·g (Leibniz rule up to the 3rd derivative)."""
    return (
        f[0] * g[0],
        f[1] * g[0] + f[0] * g[1],
        f[2] * g[0] + 2.0 * f[1] * g[1] + f[0] * g[2],
        f[3] * g[0] + 3.0 * (f[2] * g[1] + f[1] * g[2]) + f[0] * g[3],
    )
