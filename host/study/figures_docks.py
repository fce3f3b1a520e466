"""Fig. 10: joint feedback curves of an experiment's docks, read back from their recordings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from dockctl.host.recording import RecordingError, read_recording
from dockctl.host.recording.channels import TOPIC_EVENTS, TOPIC_FEEDBACK
from dockctl.host.study.figures import _pyplot
from dockctl.protocol.joints import JOINTS

DOCK_SEGMENT = "segment dock"
"""The recorded event that starts the dock stream (after homing and the approach)."""


def dock_feedback(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The joint feedback of a recording's dock segment: (t_s from its start, (N, 8) mm/deg).

    Raises:
        RecordingError: the file is missing or unreadable, or has no dock segment.
    """
    rec = read_recording(path, topics=(TOPIC_FEEDBACK, TOPIC_EVENTS))
    starts = [e.log_time_ns for e in rec.events if e.reason == DOCK_SEGMENT]
    if not starts:
        raise RecordingError(f"{path}: no {DOCK_SEGMENT!r} event")
    fb = rec.feedback
    mask = np.asarray(fb.log_time_ns) >= starts[-1]
    t_ns = np.asarray(fb.log_time_ns)[mask]
    if t_ns.size == 0:
        raise RecordingError(f"{path}: no feedback after the dock started")
    return (t_ns - t_ns[0]) / 1e9, np.asarray(fb.positions)[mask]


def draw_fig10(rows: list[dict], fig_dir: Path, n: int) -> tuple[str, int]:
    """One experiment's Fig. 10 (every repeat overlaid); returns (file name, recordings that
    could not be read)."""
    plt = _pyplot()
    fig, (ax_lin, ax_rot) = plt.subplots(1, 2, figsize=(11, 4))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    missing = 0
    for i, row in enumerate(rows):
        try:
            t_s, q = dock_feedback(row["result"]["recording"])
        except RecordingError:
            missing += 1
            continue
        for j, joint in enumerate(JOINTS):
            ax = ax_rot if joint.unit == "deg" else ax_lin
            ax.plot(t_s, q[:, j], lw=1, color=colours[j % len(colours)],
                    alpha=1.0 if i == 0 else 0.4, label=joint.name if i == 0 else None)
    ax_lin.set_ylabel("joint position (mm)")
    ax_rot.set_ylabel("joint position (deg)")
    for ax, title in ((ax_lin, "(a) linear joints"), (ax_rot, "(b) roll joints")):
        ax.set_xlabel("t from the dock's start (s)")
        ax.set_title(title)
        if ax.lines:
            ax.legend(fontsize=7, ncol=2)
    name = Path(rows[0]["cell"]["scenario"]).stem
    fig.suptitle(f"Fig. 10: joint feedback, {name}, {len(rows) - missing} dock(s)")
    fig.tight_layout()
    rel = f"fig10-{n}-{name}.png"
    fig.savefig(fig_dir / rel, dpi=80)
    plt.close(fig)
    return rel, missing
