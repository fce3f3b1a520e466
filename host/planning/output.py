"""Plan outputs: ``profile.csv``, ``plan.json``, ``pareto.csv``, ``pareto.png``, ``joints.png``, written
atomically, and the strict loader the executor uses.

Atomic: everything is written into a fresh temporary directory beside ``DIR`` and renamed onto
``DIR`` at the end (an existing ``DIR`` is moved aside first and removed after the swap). On any
error or Ctrl-C the temporary directory is removed, so ``DIR`` is either the old one, untouched, or
the complete new one.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from dockctl.host.errors import InputError
from dockctl.host.planning.pareto_csv import PARETO_CSV_FILE, write_pareto_csv
from dockctl.host.planning.pose import POSE_FIELDS, Pose, refuse_renamed_pose_keys
from dockctl.protocol.joints import JOINT_NAMES, JOINT_UNITS

if TYPE_CHECKING:  # the loader must stay light: no optimiser imports for load_plan
    from dockctl.host.planning.plan import PlanResult, VerifiedPoint

PROFILE_FILE = "profile.csv"
PLAN_FILE = "plan.json"
PARETO_FILE = "pareto.png"
JOINTS_FILE = "joints.png"
PROFILE_COLUMNS = ("t_s",) + tuple(f"{n}_{u}" for n, u in zip(JOINT_NAMES, JOINT_UNITS))
PROFILE_HEADER = ",".join(PROFILE_COLUMNS)
#: 2: the pose keys of ``start_pose``/``goal_pose`` are ``POSE_FIELDS`` (yaw/pitch/roll); a
#: version-1 file (alpha/beta/gamma) is refused naming the key now.
FORMAT_VERSION = 2
DEFAULT_PERIOD_S = 0.01
_DECIMALS = 12
_TIME_TOLERANCE_S = 1e-9

REQUIRED_KEYS = (
    "format_version", "start_pose", "goal_pose", "start_joints", "goal_joints", "objectives",
    "bound_T_s", "ratio", "pareto", "algorithm", "seed", "population", "iterations", "t_max_s",
    "limits", "decision_vector", "control_points_mm_deg", "knots_s", "profile",
)


def _pose_dict(pose: Pose) -> dict[str, float]:
    return {name: getattr(pose, name) for name in POSE_FIELDS}


def _joint_dict(values: np.ndarray) -> dict[str, float]:
    return {col: float(v) for col, v in zip(PROFILE_COLUMNS[1:], values)}


def _objectives(point: VerifiedPoint) -> dict[str, float]:
    return {"T_total_s": point.T_total_s, "jerk_max": point.jerk_max, "n_act": point.n_act}


def _margins_keys(result: PlanResult) -> dict[str, Any]:
    """plan.json's keys of the margins rule (none for the other rules)."""
    if result.margins is None:
        return {}
    ratios = result.selected.verification.ratios
    return {"margins": result.margins.to_json(), "rule": result.margins.describe(),
            "margins_source_index": result.margins_source_index,
            "margins_time_scale": result.selected.time_scale,
            "peak_fraction_of_limits": {"velocity": float(ratios[1]), "accel": float(ratios[2]),
                                        "jerk": float(ratios[3])}}


def plan_document(result: PlanResult, period_s: float, n_rows: int) -> dict[str, Any]:
    """The content of plan.json (dicts and lists only; every physical key carries its unit)."""
    sel = result.selected
    layout_n_shape = 6 * (result.options.n_free + 1)
    checks = [
        {"kind": c.kind, "joint": c.joint, "worst_abs": c.worst_abs, "limit": c.limit,
         "unit": c.unit, "time_s": c.time_s}
        for c in sel.verification.checks
    ]
    return {
        "format_version": FORMAT_VERSION,
        "start_pose": _pose_dict(result.start_pose),
        "goal_pose": _pose_dict(result.goal_pose),
        "start_joints": _joint_dict(result.start_joints),
        "goal_joints": _joint_dict(result.goal_joints),
        "objectives": _objectives(sel),
        "objective_units": {
            "T_total_s": "s",
            "jerk_max": "mm/s^3 (J4/J8 deg/s^3 scaled by their jerk-limit ratio)",
            "n_act": f"1 ({result.options.difficulty.value})",
        },
        "bound_T_s": result.bound.T_bound_s,
        "bound_per_joint_s": _joint_dict(np.array(result.bound.per_joint_s)),
        "bound_slowest_joint": JOINT_NAMES[result.bound.slowest_joint],
        "ratio": result.ratio,
        "min_time": {**_objectives(result.min_time),
                     "ratio": result.min_time.T_total_s / result.bound.T_bound_s,
                     "index": result.min_time_index},
        "pareto_columns": ["T_total_s", "jerk_max", "n_act"],
        "pareto": result.pareto_objectives.tolist(),
        "pareto_verified": result.pareto_verified.tolist(),
        "pareto_file": PARETO_CSV_FILE,
        "selected_index": result.selected_index,
        "select": result.select,
        **_margins_keys(result),
        "archive_size": result.archive_size,
        "selection_weights": list(result.weights),
        "algorithm": result.algorithm,
        "seed": result.seed,
        "population": result.population,
        "iterations": result.iterations,
        "n_eval": result.n_eval,
        "seeding": result.seeding,
        "optimise_wall_s": result.optimise_wall_s,
        "t_max_s": result.t_max_s,
        "n_free": result.options.n_free,
        "samples_per_span": result.options.samples_per_span,
        "mechanism": {"name": result.mechanism.name, "source": result.mechanism.source},
        "limits": result.mechanism.limits_dict(),
        "decision_vector": {
            "shape_increments": sel.x[:layout_n_shape].tolist(),
            "time_increments_s": sel.x[layout_n_shape:].tolist(),
        },
        "time_scale": sel.time_scale,
        "control_points_mm_deg": sel.trajectory.control_mm_deg.tolist(),
        "knots_s": sel.trajectory.knots_s.tolist(),
        "verification": {"period_s": sel.verification.period_s,
                         "n_samples": sel.verification.n_samples, "checks": checks},
        "profile": {"file": PROFILE_FILE, "period_s": period_s, "rows": n_rows},
    }


def write_profile(path: Path, times_s: np.ndarray, joints: np.ndarray) -> None:
    """profile.csv: the header, then one row per sample, every value with 12 decimals."""
    data = np.column_stack([times_s, joints])
    np.savetxt(path, data, fmt=f"%.{_DECIMALS}f", delimiter=",", header=PROFILE_HEADER,
               comments="")


def write_plan(result: PlanResult, out_dir: str | Path, period_s: float = DEFAULT_PERIOD_S,
               plots: bool = True) -> Path:
    """Write the four outputs atomically into ``out_dir``.

    Args:
        result: the plan.
        out_dir: target directory (created, or replaced as a whole if it holds only a previous
            plan's files).
        period_s: profile sample period, s (> 0, at most the whole move).
        plots: also draw pareto.png and joints.png (pareto.csv is always written).

    Returns:
        The output directory.

    Raises:
        InputError: bad period, ``out_dir`` is a file or a directory with other files in it,
            or the files cannot be written (nothing is left behind).
    """
    if not (isinstance(period_s, float | int) and math.isfinite(period_s) and period_s > 0):
        raise InputError(f"period must be a positive number of seconds, got {period_s}")
    out = Path(out_dir)
    check_output_dir(out)
    traj = result.trajectory
    times = traj.time_grid(float(period_s))
    joints = traj.joint_jets(times)[0]
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    except OSError as err:
        raise InputError(f"cannot create {out}: {err.strerror or err}") from err
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it 0700
        write_profile(tmp / PROFILE_FILE, times, joints)
        doc = plan_document(result, float(period_s), int(times.size))
        (tmp / PLAN_FILE).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        write_pareto_csv(result, tmp / PARETO_CSV_FILE)
        if plots:
            pareto_figure(result, tmp / PARETO_FILE)
            joints_figure(result, tmp / JOINTS_FILE)
        _swap_into_place(tmp, out)
    except OSError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        raise InputError(f"cannot write {out}: {err.strerror or err}") from err
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def check_output_dir(out: Path) -> None:
    """Refuse an output path that is a file, or a directory holding anything but a plan's files
    (replacing it would delete them).

    Raises:
        InputError: naming the path.
    """
    if not out.exists():
        return
    if not out.is_dir():
        raise InputError(f"output {out} exists and is not a directory")
    ours = {PROFILE_FILE, PLAN_FILE, PARETO_FILE, JOINTS_FILE, PARETO_CSV_FILE}
    others = sorted(p.name for p in out.iterdir() if p.name not in ours)
    if others:
        raise InputError(f"output {out} exists and holds other files ({', '.join(others[:3])}"
                         f"{', ...' if len(others) > 3 else ''}); refusing to replace it")


def _swap_into_place(tmp: Path, out: Path) -> None:
    if not out.exists():
        os.rename(tmp, out)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
    os.rename(out, old / "d")
    try:
        os.rename(tmp, out)
    except BaseException:
        os.rename(old / "d", out)
        raise
    finally:
        shutil.rmtree(old, ignore_errors=True)


@dataclass(frozen=True)
class LoadedPlan:
    """A plan read back from disk.

    Attributes:
        directory: where it was read from.
        document: plan.json as parsed.
        times_s: (n,) profile times, 0 .. T_total inclusive, s.
        joints: (n, 8) J1..J8 positions, mm / deg.
    """

    directory: Path
    document: dict[str, Any]
    times_s: np.ndarray
    joints: np.ndarray

    @property
    def duration_s(self) -> float:
        """T_total, s."""
        return float(self.document["objectives"]["T_total_s"])


def load_plan(directory: str | Path) -> LoadedPlan:
    """Read plan.json and profile.csv, strictly.

    Raises:
        InputError: a missing or unreadable file, malformed JSON, a missing key, a wrong CSV
            header, a non-numeric or non-finite value, non-increasing times, a first time other
            than 0 or a last time other than T_total.
    """
    d = Path(directory)
    plan_path, profile_path = d / PLAN_FILE, d / PROFILE_FILE
    try:
        doc = json.loads(plan_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{plan_path}: not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{plan_path}: cannot read: {err}") from err
    except json.JSONDecodeError as err:
        raise InputError(f"{plan_path}: not valid JSON: {err.msg} at line {err.lineno}") from err
    if not isinstance(doc, dict):
        raise InputError(f"{plan_path}: expected a JSON object")
    missing = [k for k in REQUIRED_KEYS if k not in doc]
    if missing:
        raise InputError(f"{plan_path}: missing key(s) {', '.join(missing)}")
    _check_poses(doc, plan_path)
    if doc["format_version"] != FORMAT_VERSION:
        raise InputError(f"{plan_path}: format_version {doc['format_version']!r}, "
                         f"expected {FORMAT_VERSION}")
    try:
        T = float(doc["objectives"]["T_total_s"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{plan_path}: objectives.T_total_s missing or not a number") from None
    if not (math.isfinite(T) and T > 0):
        raise InputError(f"{plan_path}: objectives.T_total_s must be positive, got {T}")
    times, joints = _read_profile(profile_path)
    if times[0] != 0.0:
        raise InputError(f"{profile_path}: first time must be 0, got {times[0]}")
    if times.size > 1 and not np.all(np.diff(times) > 0):
        row = int(np.argmin(np.diff(times) > 0)) + 3
        raise InputError(f"{profile_path}: times not strictly increasing at line {row}")
    if abs(times[-1] - T) > _TIME_TOLERANCE_S:
        raise InputError(f"{profile_path}: last time {times[-1]} s is not T_total {T} s")
    expected_rows = doc["profile"].get("rows") if isinstance(doc["profile"], dict) else None
    if expected_rows is not None and expected_rows != times.size:
        raise InputError(f"{profile_path}: {times.size} rows, plan.json says {expected_rows}")
    return LoadedPlan(directory=d, document=doc, times_s=times, joints=joints)


def _check_poses(doc: dict[str, Any], plan_path: Path) -> None:
    """``start_pose`` and ``goal_pose``: the six :data:`POSE_FIELDS`, each a finite number; a
    former key (``alpha_deg``) is named with its key now."""
    for key in ("start_pose", "goal_pose"):
        pose = doc[key]
        if not isinstance(pose, dict):
            raise InputError(f"{plan_path}: {key}: expected an object of {', '.join(POSE_FIELDS)}")
        refuse_renamed_pose_keys(pose, f"{plan_path}: {key}")
        for name in POSE_FIELDS:
            value = pose.get(name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise InputError(f"{plan_path}: {key}.{name}: expected a finite number, "
                                 f"got {value!r}")


def _read_profile(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read: {err}") from err
    lines = text.splitlines()
    if not lines or lines[0].strip() != PROFILE_HEADER:
        got = lines[0][:80] if lines else "an empty file"
        raise InputError(f"{path}: header must be {PROFILE_HEADER!r}, got {got!r}")
    if len(lines) < 2:
        raise InputError(f"{path}: no data rows")
    rows = np.empty((len(lines) - 1, len(PROFILE_COLUMNS)))
    for i, line in enumerate(lines[1:]):
        fields = line.split(",")
        if len(fields) != len(PROFILE_COLUMNS):
            raise InputError(f"{path}: line {i + 2} has {len(fields)} fields, expected "
                             f"{len(PROFILE_COLUMNS)}")
        try:
            rows[i] = [float(f) for f in fields]
        except ValueError:
            raise InputError(f"{path}: line {i + 2} has a non-numeric value") from None
    if not np.all(np.isfinite(rows)):
        bad = int(np.argmin(np.all(np.isfinite(rows), axis=1))) + 2
        raise InputError(f"{path}: line {bad} has a non-finite value")
    return rows[:, 0], rows[:, 1:]


# --- figures (matplotlib, Agg backend) ----------------------------------------------------------
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def pareto_figure(result: PlanResult, path: Path) -> None:
    """The Pareto set in objective space, the selected point marked (after the paper's Fig. 4)."""
    plt = _pyplot()
    F = result.pareto_objectives
    sel = result.selected.objectives
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.scatter(F[:, 0], F[:, 1], F[:, 2], s=10, c="tab:blue", label=f"Pareto set ({len(F)})")
    ax.scatter(*sel, s=120, c="red", marker="*", label=f"selected ({result.select})")
    ax.set_xlabel("T_total (s)")
    ax.set_ylabel("jerk_max (mm/s³)")
    ax.set_zlabel("n_act")
    ax.legend(loc="upper right", fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.scatter(F[:, 0], F[:, 1], s=10, c=F[:, 2], cmap="viridis")
    ax2.scatter(sel[0], sel[1], s=160, c="red", marker="*", label=f"selected ({result.select})")
    ax2.axvline(result.bound.T_bound_s, color="k", ls="--", lw=1,
                label=f"time-optimal bound {result.bound.T_bound_s:.2f} s")
    ax2.axvline(result.t_max_s, color="grey", ls=":", lw=1, label=f"t_max {result.t_max_s:g} s")
    ax2.set_xscale("log")
    ax2.set_xlabel("T_total (s)")
    ax2.set_ylabel("jerk_max (mm/s³)")
    ax2.legend(fontsize=8)
    fig.suptitle(f"{result.algorithm}, population {result.population}, {result.iterations} "
                 f"iterations, seed {result.seed}: T = {sel[0]:.3f} s, jerk = {sel[1]:.3f}, "
                 f"n_act = {sel[2]:.3f}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def joints_figure(result: PlanResult, path: Path, n_samples: int = 2000) -> None:
    """Position, velocity, acceleration, jerk of every joint with the limits drawn (Figs. 6-8)."""
    plt = _pyplot()
    traj = result.trajectory
    t = np.linspace(0.0, traj.duration_s, n_samples)
    jets = traj.joint_jets(t)
    limits = result.mechanism.limits_array()
    linear = [i for i, u in enumerate(JOINT_UNITS) if u == "mm"]
    roll = [i for i, u in enumerate(JOINT_UNITS) if u == "deg"]
    names = ("position", "velocity", "acceleration", "jerk")
    suffix = ("", "/s", "/s²", "/s³")
    fig, axes = plt.subplots(4, 2, figsize=(12, 11), sharex=True)
    for k in range(4):
        for col, (group, unit) in enumerate(((linear, "mm"), (roll, "deg"))):
            ax = axes[k, col]
            for j in group:
                ax.plot(t, jets[k][:, j], lw=1, label=JOINT_NAMES[j])
            for lim in sorted({limits[k, j] for j in group}):
                ax.axhline(lim, color="r", ls="--", lw=0.8)
                ax.axhline(-lim, color="r", ls="--", lw=0.8)
            ax.set_ylabel(f"{names[k]} ({unit}{suffix[k]})")
            if k == 0:
                ax.legend(fontsize=7, ncol=3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"joints along the selected trajectory (T = {traj.duration_s:.3f} s); "
                 "dashed: limits")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
