"""The fault-matrix table of docs/reliability.md, from the rows a run of
``test_fault_matrix.py`` wrote (``DOCKCTL_FAULT_TABLE=FILE``, JSON lines):

    python tests/multiprocess/fault_table.py FILE > table.md

``--passed-only`` leaves out the rows that did not meet their expectation (fault_rows.py).
"""

from __future__ import annotations

import json
import sys

HEADER = ("| Fault | Phase | Drive | Exit | Reason recorded | What stopped | Fault → e-stop (ms) "
          "| Fault → all still (ms) | J3 / J7 moved after (mm) "
          "| next status / reset / home + dock | row (s) | load |")


def _ok(rc) -> str:
    return "–" if rc is None else ("yes" if rc == 0 else f"no (exit {rc})")


def _t(v) -> str:
    return "–" if v is None else f"{v:.0f}"


def _mm(v) -> str:
    return "?" if v is None else f"{v:.2f}"


def _reason(r: dict) -> str:
    reason = (r["reason"] or "–").replace("|", "/")
    if r["rc"] == 0 and r["phase"] != "reset":
        reason = "completed, nothing stopped"
    elif reason.startswith("dockctl "):
        reason = reason.split(": ", 1)[-1]
    extra = r.get("extra", {})
    if "second_rc" in extra:
        reason += f"; second dock: exit {extra['second_rc']}"
    if "drives_still_after_kill" in extra:
        reason += ("; drives stopped on the lost host heartbeat"
                   if extra["drives_still_after_kill"] else "; DRIVES STILL MOVING")
    return reason


def row_line(r: dict) -> str:
    nxt = (" / ".join(_ok(r[k]) for k in ("status_rc", "reset_rc", "next_rc"))
           if r.get("full_check") else "next row")
    lifts = r.get("lifts_mm") or {}
    moved = " / ".join(_mm(lifts.get(j)) for j in ("J3", "J7")) if lifts else "–"
    drive = f"J{r['joint']}" if r.get("joint") else "–"
    stopped = (r.get("stopped") or "–").replace("|", "/")
    return (f"| {r['fault']} | {r['phase']} | {drive} | {r['rc']} | {_reason(r)} | {stopped} | "
            f"{_t(r['detect_ms'])} | {_t(r['stopped_ms'])} | {moved} | {nxt} | "
            f"{r.get('row_s', 0):.0f} | {r['load']} |")


def main(argv: list[str]) -> int:
    passed_only = "--passed-only" in argv
    path = [a for a in argv if not a.startswith("--")][0]
    rows = [json.loads(line) for line in open(path) if line.strip()]
    print(HEADER)
    print("|" + "---|" * HEADER.count(" | ") + "---|")
    for r in rows:
        if passed_only and not r.get("passed"):
            continue
        print(row_line(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
