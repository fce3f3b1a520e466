"""The fault-matrix table of docs/reliability.md, from the rows a run of
``test_fault_matrix.py`` wrote (``DOCKCTL_FAULT_TABLE=FILE``, JSON lines):

    python tests/multiprocess/fault_table.py FILE > table.md
"""

from __future__ import annotations

import json
import sys


def _ok(rc) -> str:
    return "–" if rc is None else ("yes" if rc == 0 else f"no (exit {rc})")


def _t(v) -> str:
    return "–" if v is None else f"{v:.0f}"


def main(path: str) -> int:
    rows = [json.loads(line) for line in open(path) if line.strip()]
    print("| Fault | Phase | Exit | Reason recorded | Fault → e-stop (ms) | Fault → all still (ms)"
          " | next status / reset / home + dock | load |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        reason = (r["reason"] or "–").replace("|", "/")
        if r["rc"] == 0:
            reason = "completed, nothing stopped"
        elif reason.startswith("dockctl "):
            reason = reason.split(": ", 1)[-1]
        extra = r.get("extra", {})
        if "second_rc" in extra:
            reason += f"; second dock: exit {extra['second_rc']}"
        if "drives_still_after_kill" in extra:
            reason += ("; drives stopped on the lost host heartbeat"
                       if extra["drives_still_after_kill"] else "; DRIVES STILL MOVING")
        nxt = " / ".join(_ok(r[k]) for k in ("status_rc", "reset_rc", "next_rc"))
        print(f"| {r['fault']} | {r['phase']} | {r['rc']} | {reason} | {_t(r['detect_ms'])} | "
              f"{_t(r['stopped_ms'])} | {nxt} | {r['load']} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1]))
