"""The report's Table 5 section and Fig. 10: the study's docks beside the paper's.

Per experiment and rule (one scenario on one mechanism with one selection rule, all its
repeats): the time / bound and peak jerk share of the executed plan, the dock time (the dock
stream's duration, ``total_time_s`` of ``dockctl dock --json``; the approach to the start pose
is not part of it) and the planned time as mean and sample standard deviation, the largest
following error of each joint (mean over repeats of each dock's maximum, and the maximum), and
the final pose error (mean over repeats of |error| per pose component). Fig. 10: every
repeat's joint feedback during the dock segment, read back from its recording.
"""

from __future__ import annotations

import shlex
from collections import defaultdict
from pathlib import Path

import numpy as np
from dockctl.host.study import paper_numbers as paper
from dockctl.host.study.dock_task import dock_command
from dockctl.host.study.docks import DOCK_SELECT, DockCell
from dockctl.protocol.joints import JOINTS, POSE_FIELDS

POSE_KEYS = POSE_FIELDS
JOINT_KEYS = tuple(f"{j.name}_{j.unit}" for j in JOINTS)


def is_dock_row(row: dict) -> bool:
    """Whether a results row is a dock task's."""
    return row["cell"].get("kind") == "dock"


def _mean_sd(values: list[float]) -> str:
    if not values:
        return "—"
    v = np.asarray(values, dtype=float)
    sd = f"{v.std(ddof=1):.3f}" if v.size > 1 else "n/a"
    return f"{v.mean():.3f} ({sd})"


def _experiment_number(scenario: str) -> int | None:
    stem = Path(scenario).stem
    head, _, tail = stem.rpartition("-")
    return int(tail) if head == "table5" and tail.isdigit() else None


def _paper_time(scenario: str) -> str:
    n = _experiment_number(scenario)
    return f"{paper.TABLE5_TIMES_S[n]:g} s" if n in paper.TABLE5_TIMES_S else "—"


def _name(cell: dict) -> tuple[str, str]:
    return Path(cell["scenario"]).name, Path(cell["mechanism"]).name or "its own mechanism"


def _label(cell: dict) -> str:
    return f"{_name(cell)[0]} ({cell['select']})"


def _worst(ok: list[dict], field: str, keys: tuple[str, ...], unit: str) -> float:
    return max(abs(r["result"][field][k]) for r in ok for k in keys if k.endswith(unit))


def _plan_figure(ok: list[dict], key: str, sub: str | None = None) -> list[float]:
    """A plan figure of the dock summaries (absent from summaries of older recordings)."""
    out = []
    for r in ok:
        value = r["result"].get(key)
        if sub is not None and isinstance(value, dict):
            value = value.get(sub)
        if isinstance(value, (int, float)):
            out.append(float(value))
    return out


def _max_or_dash(values: list[float], fmt: str) -> str:
    return format(max(values), fmt) if values else "—"


def _summary_table(lines: list[str], groups: dict) -> dict[str, list[float]]:
    lines += ["| experiment | mechanism | rule | docks ok / run | dock time s, mean (sd) | "
              "time / bound, mean (sd) | peak jerk, share of limit (worst) | planned s, "
              "mean (sd) | worst following error, mm / deg | worst final pose error, mm / deg "
              "| paper |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    times_by_rule: dict[str, list[float]] = defaultdict(list)
    for key, rows in groups.items():
        exp, mech = _name(rows[0]["cell"])
        rule = rows[0]["cell"]["select"]
        ok = [r for r in rows if r["status"] == "ok"]
        refused = [r for r in rows if r["status"] == "refused"]
        if refused and not ok:
            lines.append(f"| {exp} | {mech} | {rule} | refused | {refused[0]['error']} | | | | "
                         f"| | {_paper_time(key[0])} |")
            continue
        times = [r["result"]["total_time_s"] for r in ok]
        times_by_rule[rule] += times
        ratio = _plan_figure(ok, "ratio")
        jerk = _plan_figure(ok, "peak_fraction_of_limits", "jerk")
        worst_f = (f"{_worst(ok, 'max_following_error', JOINT_KEYS, '_mm'):.4f} / "
                   f"{_worst(ok, 'max_following_error', JOINT_KEYS, '_deg'):.4f}" if ok else "—")
        worst_e = (f"{_worst(ok, 'final_pose_error', POSE_KEYS, '_mm'):.4f} / "
                   f"{_worst(ok, 'final_pose_error', POSE_KEYS, '_deg'):.4f}" if ok else "—")
        lines.append(f"| {exp} | {mech} | {rule} | {len(ok)} / {len(rows)} | {_mean_sd(times)} | "
                     f"{_mean_sd(ratio)} | {_max_or_dash(jerk, '.3f')} | "
                     f"{_mean_sd([r['result']['planned_time_s'] for r in ok])} | {worst_f} | "
                     f"{worst_e} | {_paper_time(key[0])} |")
    return times_by_rule


def _per_joint_table(lines: list[str], groups: dict) -> None:
    lines += ["", "Largest following error of each joint (|setpoint − feedback|, mm or deg): "
              "mean over repeats of each dock's maximum [maximum].", "",
              "| experiment | " + " | ".join(JOINT_KEYS) + " |",
              "|---|" + "---|" * len(JOINT_KEYS)]
    for rows in groups.values():
        ok = [r for r in rows if r["status"] == "ok"]
        if not ok:
            continue
        cols = []
        for k in JOINT_KEYS:
            v = np.array([r["result"]["max_following_error"][k] for r in ok])
            cols.append(f"{v.mean():.4f} [{v.max():.4f}]")
        lines.append(f"| {_name(ok[0]['cell'])[0]} | " + " | ".join(cols) + " |")
    lines += ["", "Final pose error (measured − goal): mean over repeats of |error|.", "",
              "| experiment | " + " | ".join(POSE_KEYS) + " |", "|---|" + "---|" * 6]
    for rows in groups.values():
        ok = [r for r in rows if r["status"] == "ok"]
        if ok:
            cols = [f"{np.mean([abs(r['result']['final_pose_error'][k]) for r in ok]):.5f}"
                    for k in POSE_KEYS]
            lines.append(f"| {_label(ok[0]['cell'])} | " + " | ".join(cols) + " |")


def table5_section(lines: list[str], rows: list[dict], fig_dir: Path, figures_rel: str) -> None:
    """Append the Table 5 section (and draw Fig. 10) for the dock rows of a study."""
    from dockctl.host.study.figures_docks import draw_fig10

    groups: dict[tuple, list[dict]] = defaultdict(list)
    order = {rule: i for i, rule in enumerate(DOCK_SELECT)}
    for r in sorted(rows, key=lambda r: (r["cell"]["scenario"], r["cell"]["mechanism"],
                                         order.get(r["cell"]["select"], 99),
                                         r["cell"]["repeat"])):
        groups[(r["cell"]["scenario"], r["cell"]["mechanism"], r["cell"]["select"])].append(r)
    c0 = rows[0]["cell"]
    rules = sorted({r["cell"]["select"] for r in rows}, key=lambda x: order.get(x, 99))
    lines += ["", "## Table 5: docks on the virtual axes", "",
              f"Embedded docks (virtual drives), one at a time per host; each plans with "
              f"{c0['algorithm']}, population {c0['population']}, {c0['iterations']} iterations, "
              f"t_max {c0['t_max_s']:g} s, seed + repeat, with each rule ({', '.join(rules)}: "
              "margins is dock's default, the fastest trajectory within 80 % of the jerk and "
              "90 % of the acceleration limits; average the paper's eq. 31). Dock time: the dock "
              "stream alone (the approach to the experiment's start pose is not in it); time / "
              "bound against the move's time-optimal bound; peak jerk of the executed plan as "
              "the largest share of any joint's limit. Mean and sample standard deviation over "
              "repeats.", ""]
    times_by_rule = _summary_table(lines, groups)
    lines.append("")
    for rule in rules:
        times = times_by_rule.get(rule, [])
        overall = _mean_sd(times) if times else "—"
        lines.append(f"- {rule}: {overall} s over {len(times)} dock(s)")
    lines += ["", f"The paper: {paper.TABLE5_MEAN_S} s mean over its five experiments."]
    _per_joint_table(lines, groups)
    lines += ["", "Reproduce one dock of each experiment that ran (its first docked repeat):", ""]
    for rows_ in groups.values():
        ran = [r for r in rows_ if r["status"] != "refused"]
        if not ran:
            continue
        first = next((r for r in ran if r["status"] == "ok"), ran[0])
        cell = DockCell.from_dict(first["cell"])
        rec = (first.get("result") or {}).get("recording", "FILE.mcap")
        lines.append(f"- `{shlex.join(['dockctl', *dock_command(cell, Path(rec))])}`")
    failed = [r for r in rows if r["status"] == "failed"]
    if failed:
        lines += ["", "Failed docks:", ""]
        lines += [f"- {_name(r['cell'])[0]} repeat {r['cell']['repeat']}: {r['error']}"
                  for r in failed]
    lines += ["", "### Fig. 10: joint feedback during the dock", ""]
    for n, rows_ in enumerate(groups.values()):
        ok = [r for r in rows_ if r["status"] == "ok"]
        if not ok:
            continue
        rel, missing = draw_fig10(ok, fig_dir, n)
        exp = _label(ok[0]["cell"])
        lines += [f"![Fig. 10, {exp}]({figures_rel}/{rel})", "",
                  f"Fig. 10, {exp}: feedback of the linear (left) and roll (right) joints, every "
                  f"repeat overlaid, from its recording (`dockctl replay` reads them)."
                  + (f" {missing} recording(s) not on this host." if missing else ""), ""]
