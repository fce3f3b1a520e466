"""DIR/report.md and DIR/figures/: the study beside the paper's Tables 2–3, 5 and Figs. 4, 6, 10.

Rows are grouped by everything but algorithm, seeding and seed (scenario, mechanism, budget,
archive size, t_max); within a group every statistic is over seeds: median and interquartile
range (25th–75th percentile). Hypervolume: of each run's reported front, every objective divided
by 1.1 × its maximum over the group (so runs of one group share one reference), reference point
(1, 1, 1), pymoo's ``HV``. LC-SSA against SSA: scipy's Wilcoxon signed-rank test, paired by seed.
Dock tasks get their own section (Table 5, Fig. 10: ``report_docks.py``).
"""

from __future__ import annotations

import datetime
import os
import shlex
from collections import defaultdict
from pathlib import Path

import numpy as np
from dockctl.host.study import paper_numbers as paper
from dockctl.host.study.cell import Cell
from dockctl.host.study.study_file import Study
from dockctl.host.study.report_docks import is_dock_row, table5_section
from dockctl.host.study.results import RESULTS_FILE, read_rows

REPORT_FILE = "report.md"
FIGURES_DIR = "figures"
OBJ = ("T_total_s", "jerk_max", "n_act")


def _stat(values) -> str:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return "—"
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return f"{med:.3f} [{q1:.3f}–{q3:.3f}]"


def _key(cell: Cell) -> tuple:
    return (cell.scenario, cell.mechanism, cell.population, cell.iterations, cell.archive_size,
            cell.t_max_s)


def plan_command(cell: Cell) -> str:
    """The ``dockctl plan`` command that reproduces one cell."""
    args = ["dockctl", "plan", "--scenario", cell.scenario]
    if cell.mechanism:
        args += ["--mechanism", cell.mechanism]
    args += ["--algorithm", cell.algorithm, "--seed", str(cell.seed), "--population",
             str(cell.population), "--iterations", str(cell.iterations), "--seeding",
             cell.seeding, "--archive-size", str(cell.archive_size), "--t-max-s",
             f"{cell.t_max_s:g}", "--select", cell.select]
    return shlex.join(args)


def _hypervolumes(rows: list[dict]) -> dict[str, float]:
    from pymoo.indicators.hv import HV

    fronts = {r["task"]: np.asarray(r["result"]["pareto"], dtype=float) for r in rows}
    ref = 1.1 * np.max(np.concatenate(list(fronts.values())), axis=0)
    hv = HV(ref_point=np.ones(3))
    return {t: float(hv(F / ref)) for t, F in fronts.items()}


def _wilcoxon(a: dict[int, float], b: dict[int, float]) -> str:
    from scipy.stats import wilcoxon

    seeds = sorted(set(a) & set(b))
    x = np.array([a[s] for s in seeds])
    y = np.array([b[s] for s in seeds])
    if len(seeds) < 2:
        return f"n = {len(seeds)}: too few paired seeds"
    if np.all(x == y):
        return f"n = {len(seeds)}: identical in every seed"
    try:
        res = wilcoxon(x, y)
    except ValueError as err:
        return f"n = {len(seeds)}: {err}"
    return f"n = {len(seeds)}, W = {res.statistic:g}, p = {res.pvalue:.3g}"


def _table2(lines: list[str], by: dict, seedings: list[str]) -> None:
    lines += ["", "### Table 2: single-objective optima (verified on the 1 ms grid)", "",
              "| algorithm | point | seeding | T_total s | jerk_max mm/s³ | n_act | paper |",
              "|---|---|---|---|---|---|---|"]
    for algo in ("lcssa", "ssa", "nsga2"):
        for rule in ("fastest", "smoothest", "easiest"):
            for seeding in seedings:
                rows = by.get((algo, seeding), [])
                if not rows:
                    continue
                ext = [r["result"]["extremes"].get(rule) for r in rows]
                cols = [_stat([e[o] if e else None for e in ext]) for o in OBJ]
                ref = ""
                if algo in paper.TABLE2:
                    t, j, n = paper.TABLE2[algo][rule]
                    note = paper.impossible(j)
                    ref = (f"{paper.TABLE2_LABELS[algo][rule]}: {t:g} s, {j:g} mm/s³, {n:g}"
                           + (f" — **{note}**" if note else ""))
                lines.append(f"| {algo} | {rule} | {seeding} | " + " | ".join(cols)
                             + f" | {ref} |")


def _pareto_counts(rows: list[dict]) -> str:
    """The archived Pareto points over seeds; where the archive was full, the count is its cap,
    not the front's size, and the cell says so."""
    sizes = [r["result"]["pareto_size"] for r in rows]
    caps = [r["cell"].get("archive_size") or 0 for r in rows]
    full = sum(1 for n, cap in zip(sizes, caps) if cap and n >= cap)
    text = _stat(sizes)
    if full:
        text += (f"; the archive was full (cap {max(caps)}) in {full} of {len(rows)} runs: "
                 "the front holds at least that many")
    return text


def _table3(lines: list[str], by: dict, seedings: list[str]) -> None:
    lines += ["", "### Table 3: the selected (average-optimal) point, and the Pareto counts", "",
              "| algorithm | seeding | T_total s | jerk_max mm/s³ | n_act | Pareto points | "
              "paper |", "|---|---|---|---|---|---|---|"]
    for algo in ("lcssa", "ssa", "nsga2"):
        for seeding in seedings:
            rows = by.get((algo, seeding), [])
            if not rows:
                continue
            cols = [_stat([r["result"]["selected"][o] for r in rows]) for o in OBJ]
            count = _pareto_counts(rows)
            ref = ""
            if algo in paper.TABLE3:
                t, j, n = paper.TABLE3[algo]
                ref = f"{t:g} s, {j:g} mm/s³, {n:g}; {paper.PARETO_COUNTS[algo]} points"
            lines.append(f"| {algo} | {seeding} | " + " | ".join(cols) + f" | {count} | {ref} |")


def _comparison(lines: list[str], by: dict, seedings: list[str], hv: dict[str, float]) -> None:
    lines += ["", "### LC-SSA against SSA (paired by seed)", "",
              "| seeding | T_total improvement of the selected point, % (median [IQR]) | "
              "Wilcoxon on T_total | hypervolume LC-SSA | hypervolume SSA | Wilcoxon on HV |",
              "|---|---|---|---|---|---|"]
    for seeding in seedings:
        lc = {r["cell"]["seed"]: r for r in by.get(("lcssa", seeding), [])}
        ss = {r["cell"]["seed"]: r for r in by.get(("ssa", seeding), [])}
        if not lc or not ss:
            continue
        t_lc = {s: r["result"]["selected"]["T_total_s"] for s, r in lc.items()}
        t_ss = {s: r["result"]["selected"]["T_total_s"] for s, r in ss.items()}
        imp = [100.0 * (t_ss[s] - t_lc[s]) / t_ss[s] for s in sorted(set(t_lc) & set(t_ss))]
        h_lc = {s: hv[r["task"]] for s, r in lc.items()}
        h_ss = {s: hv[r["task"]] for s, r in ss.items()}
        lines.append(f"| {seeding} | {_stat(imp)} (paper: {paper.TABLE3_IMPROVEMENT_PERCENT} %) "
                     f"| {_wilcoxon(t_lc, t_ss)} | {_stat(h_lc.values())} | "
                     f"{_stat(h_ss.values())} | {_wilcoxon(h_lc, h_ss)} |")


def _group_section(lines: list[str], key: tuple, rows: list[dict], fig_dir: Path, n: int) -> None:
    from dockctl.host.study import figures

    by: dict[tuple, list[dict]] = defaultdict(list)
    for r in sorted(rows, key=lambda r: r["cell"]["seed"]):
        by[(r["cell"]["algorithm"], r["cell"]["seeding"])].append(r)
    seedings = sorted({r["cell"]["seeding"] for r in rows}, key=lambda s: s != "ruckig")
    scenario, mechanism, pop, its, archive, t_max = key
    seeds = sorted({r["cell"]["seed"] for r in rows})
    lines += ["", f"## {Path(scenario).name} on {Path(mechanism).name or 'its own mechanism'}",
              "", f"Population {pop}, {its} iterations (the paper: {paper.BUDGET['population']}, "
              f"{paper.BUDGET['iterations']}), archive {'unbounded' if archive == 0 else archive}"
              f", t_max {t_max:g} s, seeds {seeds[0]}–{seeds[-1]} ({len(seeds)}). Bound "
              f"(ruckig, time-optimal): {rows[0]['result']['bound_T_s']:.3f} s."]
    hv = _hypervolumes(rows)
    _table2(lines, by, seedings)
    _table3(lines, by, seedings)
    _comparison(lines, by, seedings, hv)
    lines += ["", "### Figures", ""]
    for name, title, rel, cells in figures.draw_group(by, seedings, hv, fig_dir, n):
        lines.append(f"![{title}]({FIGURES_DIR}/{rel})")
        lines.append("")
        lines += [f"{title}; reproduce a run with `{plan_command(c)}`." for c in cells[:2]]
        lines.append("")


def write_report(study: Study, out_dir: Path, command: str, docks: bool = True) -> Path:
    """Write DIR/report.md and DIR/figures/*.png from DIR/results.jsonl (replaced atomically).

    Args:
        docks: include the study's dock tasks (False: ``--plans-only``).

    Returns:
        The report path.
    """
    rows = read_rows(out_dir / RESULTS_FILE)
    wanted = {c.task_id for c in study.cells() + (study.dock_cells() if docks else [])}
    rows = [r for r in rows if r["task"] in wanted]
    dock_rows = [r for r in rows if is_dock_row(r)]
    refused = [r for r in dock_rows if r["status"] == "refused"]
    ok = [r for r in rows if r["status"] == "ok" and not is_dock_row(r)]
    failed = [r for r in rows if r["status"] == "failed" and not is_dock_row(r)]
    now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    lines = [f"# Study: {study.name}", "",
             f"Every number below was made by `{command}` (study file {study.source}); written "
             f"{now}, load average {load} on {os.cpu_count()} cores.",
             f"{len(wanted)} tasks: {len(ok)} plans ok, {len(failed)} plans failed, "
             f"{len(dock_rows) - len(refused)} docks run, {len(refused)} docks refused, "
             f"{len(wanted) - len(rows)} not run. Plans: medians and interquartile ranges over "
             "seeds; every objective is verified on the 1 ms grid (time-stretched where "
             "needed)."]
    if not dock_rows:
        lines += ["", f"Paper's Table 5 mean dock time: {paper.TABLE5_MEAN_S} s (this study "
                  "ran no docks: a `docks:` section adds them, docs/study.md)."]
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in ok:
        groups[_key(Cell.from_dict(r["cell"]))].append(r)
    fig_dir = out_dir / FIGURES_DIR
    fig_dir.mkdir(exist_ok=True)
    for n, (key, group_rows) in enumerate(sorted(groups.items())):
        _group_section(lines, key, group_rows, fig_dir, n)
    if dock_rows:
        table5_section(lines, dock_rows, fig_dir, FIGURES_DIR)
    if failed:
        lines += ["", "## Failed tasks", "", "| algorithm | seed | seeding | error |",
                  "|---|---|---|---|"]
        for r in failed:
            c = r["cell"]
            lines.append(f"| {c['algorithm']} | {c['seed']} | {c['seeding']} | {r['error']} |")
    path = out_dir / REPORT_FILE
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path
