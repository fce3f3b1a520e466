"""Plot a recording: setpoint and feedback per joint, and their difference (tracking error)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from dockctl.host.errors import InputError
from dockctl.host.recording.analysis import motion_start_host_s, tracking, window_mask
from dockctl.host.recording.channels import JOINT_FIELDS
from dockctl.host.recording.errors import RecordingError
from dockctl.host.recording.reader import Recording

IMAGE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".eps")
GAP_FACTOR = 10.0
"""A jump in time of more than this many typical sample periods (or 0.1 s) breaks a curve."""


def check_plot_path(text: str) -> Path:
    """The ``--plot`` file: ``.png`` appended when there is no suffix.

    Raises:
        InputError: a suffix that is no image format matplotlib writes (exit 2).
    """
    path = Path(text)
    if not path.suffix:
        return path.with_name(path.name + ".png")
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise InputError(f"--plot {text}: unknown image format {path.suffix!r}; use one of "
                         f"{', '.join(IMAGE_SUFFIXES)}")
    return path


def gapped(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` with a NaN inserted wherever no samples were taken, so a plotted line breaks
    there (between two streams) instead of joining the two sides with a straight line."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(t) < 3:
        return t, y
    dt = np.diff(t)
    limit = max(GAP_FACTOR * float(np.median(dt)), 0.1)
    cuts = np.flatnonzero(dt > limit) + 1
    return np.insert(t, cuts, np.nan), np.insert(y, cuts, np.nan, axis=0)


def _widen_flat(ax, values: np.ndarray) -> None:
    # A constant error (rounding noise only) would get a 1e-13-wide axis: give it room.
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return
    lo, hi = float(finite.min()), float(finite.max())
    if hi - lo < 1e-6:
        pad = max(abs(hi) * 0.2, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)


def plot_tracking(
    rec: Recording, out: str | Path, start_s: float | None = None, end_s: float | None = None
) -> Path:
    """Write a PNG: per joint, setpoint and feedback (left) and setpoint − feedback (right).

    Args:
        rec: the recording.
        out: the PNG path (parent directories are created).
        start_s, end_s: window, seconds since the first message; None = open.

    Returns:
        The path written.

    Raises:
        RecordingError: the PNG cannot be written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    t0 = motion_start_host_s(rec)
    sp_mask, fb_mask = _tracking_masks(rec, start_s, end_s)
    track = tracking(rec, start_s, end_s)
    fig, axes = plt.subplots(len(JOINT_FIELDS), 2, figsize=(12, 16), sharex=True, squeeze=False)
    for j, field in enumerate(JOINT_FIELDS):
        _plot_joint(axes[j], rec, j, field, (sp_mask, fb_mask), track, t0)
    if axes[0][0].get_legend_handles_labels()[0]:
        axes[0][0].legend(loc="best", fontsize=8)
    axes[0][0].set_title("setpoint vs feedback", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("time since motion start (s, host clock)")
    fig.suptitle(f"{rec.path.name}: tracking (setpoint − feedback)")
    fig.tight_layout()
    _save(plt, fig, out)
    return out


def _tracking_masks(rec: Recording, start_s: float | None,
                    end_s: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Which setpoints and which feedback samples the tracking plot shows."""
    sp, fb = rec.setpoints, rec.feedback
    sp_mask = window_mask(sp.log_time_ns, rec, start_s, end_s)
    fb_mask = window_mask(fb.log_time_ns, rec, start_s, end_s)
    if start_s is None and len(sp):
        # Feedback before the first setpoint is mostly homing from arbitrary power-up counts:
        # by default the plot starts 1 s before the first motion (--start-s shows the rest).
        fb_mask &= fb.host_time_s >= np.nanmin(sp.host_time_s) - 1.0
    return sp_mask, fb_mask


def _plot_joint(row, rec: Recording, j: int, field: str,
                masks: tuple[np.ndarray, np.ndarray], track, t0: float) -> None:
    """One joint's row: positions (left) and setpoint − feedback (right)."""
    left, right = row
    sp, fb = rec.setpoints, rec.feedback
    sp_mask, fb_mask = masks
    unit = field.split("_")[1]
    if len(sp):
        left.plot(*gapped(sp.host_time_s[sp_mask] - t0, sp.positions[sp_mask, j]),
                  label="setpoint", lw=1.2)
    if len(fb):
        left.plot(*gapped(fb.host_time_s[fb_mask] - t0, fb.positions[fb_mask, j]), "--",
                  label="feedback", lw=1.0)
    left.set_ylabel(f"{field.split('_')[0]} ({unit})")
    right.plot(*gapped(track.time_s, track.error[:, j]), color="tab:red", lw=1.0)
    _widen_flat(right, track.error[:, j])
    right.set_ylabel(f"error ({unit})")
    stats = track.stats[j]
    if np.isfinite(stats.max_abs):
        right.set_title(
            f"max {stats.max_abs:.4g} {unit}, RMS {stats.rms:.4g} {unit}", fontsize=8
        )
    for ax in (left, right):
        ax.grid(True, alpha=0.3)
        ax.ticklabel_format(axis="y", useOffset=False)  # no "1e-13+1e-1" on flat errors


def _save(plt, fig, out: Path) -> None:
    """Write the figure as a PNG and close it.

    Raises:
        RecordingError: the PNG cannot be written.
    """
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=80)
    except OSError as err:
        raise RecordingError(f"cannot write plot {out}: {err.strerror or err}") from err
    finally:
        plt.close(fig)
