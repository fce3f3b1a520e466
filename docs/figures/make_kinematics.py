"""Draw docs/figures/kinematics.png: frames, support points and joints of the dual 2-PPPR mechanism.

Run: ``.venv/bin/python docs/figures/make_kinematics.py`` (matplotlib, no display needed).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch, Rectangle

L_MM = 1150.0
SEG_LEN_MM, SEG_DIA_MM = 2600.0, 400.0


def _arrow(ax, x0, y0, dx, dy, text, color, off=(0, 0)):
    ax.add_patch(
        FancyArrowPatch(
            (x0, y0), (x0 + dx, y0 + dy), arrowstyle="<->", mutation_scale=14, color=color, lw=2
        )
    )
    ax.text(
        x0 + dx / 2 + off[0],
        y0 + dy / 2 + off[1],
        text,
        color=color,
        ha="center",
        va="center",
        fontsize=10,
        fontweight="bold",
    )


def _panel(ax, title, vlabel, joints_v):
    ax.add_patch(
        Rectangle(
            (-SEG_LEN_MM / 2, -SEG_DIA_MM / 2),
            SEG_LEN_MM,
            SEG_DIA_MM,
            fc="#dde6f0",
            ec="#33557a",
            lw=1.5,
        )
    )
    ax.plot([-1500, 1500], [0, 0], ls="--", color="#33557a", lw=0.8)
    for i, x in enumerate((-L_MM, L_MM)):
        ax.plot([x], [0], "o", color="k", ms=8)
        ax.text(x + 40, -60, f"support {i + 1}, x = {x:+.0f} mm", ha="left", va="top", fontsize=8)
        _arrow(ax, x - 220, 0, 440, 0, joints_v[i][0], "#b03030", off=(0, 60))
        _arrow(
            ax,
            x,
            -330,
            0,
            660,
            joints_v[i][1],
            "#2f7d32",
            off=(110, 250),
        )
    ax.plot([0], [0], "+", color="k", ms=12, mew=2)
    ax.text(30, 30, "T (segment centre)", fontsize=8)
    ax.annotate("", xy=(1750, 0), xytext=(1400, 0), arrowprops={"arrowstyle": "->", "lw": 2})
    ax.text(1760, 0, "x (segment axis,\ndocking)", va="center", fontsize=9)
    ax.annotate("", xy=(-1600, 450), xytext=(-1600, 100), arrowprops={"arrowstyle": "->", "lw": 2})
    ax.text(-1600, 470, vlabel, ha="center", fontsize=10)
    ax.set_title(title, fontsize=11)
    ax.set_xlim(-1800, 2200)
    ax.set_ylim(-600, 600)
    ax.set_aspect("equal")
    ax.axis("off")


def main() -> None:
    fig, (top, side) = plt.subplots(2, 1, figsize=(9, 8.5))
    _panel(top, "Top view (world x-y): yaw ψ about z", "y", [("J1", "J2"), ("J5", "J6")])
    top.text(
        0,
        -520,
        "q_i = T + x_i·u,   u = R·e_x = (cos ψ cos θ, sin ψ cos θ, −sin θ)",
        ha="center",
        fontsize=9,
    )
    _panel(
        side,
        "Side view (world x-z): pitch θ about y; roll φ about x on J4 = J8",
        "z",
        [("J1", "J3"), ("J5", "J7")],
    )
    side.text(
        0,
        -520,
        "J3 ≈ Δz + L sin θ,  J7 ≈ Δz − L sin θ  (L = 1150 mm);  J4 = J8 = φ − φ_zero",
        ha="center",
        fontsize=9,
    )
    fig.suptitle(
        "dockctl: dual 2-PPPR mechanism, R = Rz(ψ)·Ry(θ)·Rx(φ) (yaw, pitch, roll), mm and degrees", fontsize=12
    )
    fig.tight_layout()
    out = Path(__file__).with_name("kinematics.png")
    fig.savefig(out, dpi=110)
    print(out)


if __name__ == "__main__":
    main()
