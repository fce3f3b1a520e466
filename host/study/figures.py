"""The report's figures (matplotlib, Agg): hypervolumes, Fig. 4 fronts, Fig. 6 pose curves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from dockctl.host.study.cell import Cell

COLOURS = {"lcssa": "tab:blue", "ssa": "tab:orange", "nsga2": "tab:green"}
POSE_LABELS = ("x mm", "y mm", "z mm", "yaw deg", "pitch deg", "roll deg")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_group(by: dict, seedings: list[str], hv: dict[str, float], fig_dir: Path, n: int
               ) -> list[tuple[str, str, str, list[Cell]]]:
    """Draw one group's figures; returns (name, title, file, cells shown) per figure."""
    out = []
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    labels, data = [], []
    for (algo, seeding), rows in sorted(by.items()):
        labels.append(f"{algo}\n{seeding}")
        data.append([hv[r["task"]] for r in rows])
    ax.boxplot(data)
    ax.set_xticks(range(1, len(labels) + 1), labels)
    ax.set_ylabel("hypervolume (normalised)")
    fig.tight_layout()
    rel = f"hypervolume-{n}.png"
    fig.savefig(fig_dir / rel, dpi=80)
    plt.close(fig)
    out.append(("hv", "Hypervolume over seeds", rel, []))
    for seeding in seedings:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        shown = []
        for algo in ("ssa", "lcssa"):
            for i, r in enumerate(by.get((algo, seeding), [])):
                F = np.asarray(r["result"]["pareto"])
                ax.scatter(F[:, 0], F[:, 1], s=6, alpha=0.5, c=COLOURS[algo],
                           label=algo if i == 0 else None)
                if i == 0:
                    shown.append(Cell.from_dict(r["cell"]))
        ax.set_xscale("log")
        ax.set_xlabel("T_total (s)")
        ax.set_ylabel("jerk_max (mm/s³)")
        ax.legend()
        ax.set_title(f"Fig. 4: fronts of every seed, seeding {seeding}")
        fig.tight_layout()
        rel = f"fig4-{n}-{seeding}.png"
        fig.savefig(fig_dir / rel, dpi=80)
        plt.close(fig)
        out.append(("fig4", f"Fig. 4, LC-SSA and SSA fronts overlaid (seeding {seeding})", rel,
                    shown))
    out.append(_fig6(plt, by, seedings[0], fig_dir, n))
    return out


def _fig6(plt, by: dict, seeding: str, fig_dir: Path, n: int):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    shown = []
    for algo, ls in (("lcssa", "-"), ("ssa", "--")):
        rows = by.get((algo, seeding), [])
        if not rows:
            continue
        r = rows[0]
        shown.append(Cell.from_dict(r["cell"]))
        curve = r["result"]["pose_curve"]
        t = np.asarray(curve["t_s"])
        P = np.asarray(curve["poses_mm_deg"])
        P = P - P[0]
        for k in range(6):
            axes[k // 3].plot(t, P[:, k], ls=ls, label=f"{algo} {POSE_LABELS[k]}")
    axes[0].set_ylabel("position change from start (mm)")
    axes[1].set_ylabel("angle change from start (deg)")
    for ax in axes:
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=7, ncol=2)
    fig.suptitle(f"Fig. 6: pose-space curves of the selected trajectory (our frame), seeding "
                 f"{seeding}, first seed")
    fig.tight_layout()
    rel = f"fig6-{n}.png"
    fig.savefig(fig_dir / rel, dpi=80)
    plt.close(fig)
    return ("fig6", "Fig. 6, pose-space curves of the selected trajectory", rel, shown)
