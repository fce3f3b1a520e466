"""``dockctl estop | reset | status``: the drives' safety and state, parsed and printed.

``dockctl estop`` goes straight onto a shared bus from any terminal; ``status`` listens only.
"""

from __future__ import annotations

import argparse
import json

from dockctl.host.cli.common import add_machine_arguments, alarm, command_run, configs
from dockctl.host.executor.commands import reset_command, status_command
from dockctl.host.executor.estop import operator_estop
from dockctl.host.transport.bus import add_bus_arguments, bus_from_args


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add estop, reset and status."""
    p = subparsers.add_parser("estop", help="e-stop every drive now (one NMT broadcast)")
    add_bus_arguments(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run_estop)

    p = subparsers.add_parser("reset", help="leave E-STOP: NMT start, clear faults, disable")
    add_machine_arguments(p, record=False)
    p.set_defaults(func=run_reset)

    p = subparsers.add_parser("status", help="NMT and CiA 402 state, homed, position, faults "
                              "(listens only: sends nothing)")
    p.add_argument("--query", action="store_true", help="also read the drives by SDO (for "
                   "drives in PRE-OPERATIONAL, which send no PDOs); no host heartbeat")
    add_machine_arguments(p, record=False)
    p.set_defaults(func=run_status)


def run_estop(args) -> int:
    """Send the e-stop frame; on a shared bus, report which drives acknowledged (none: exit 4)."""
    out = operator_estop(bus_from_args(args), alarm).to_json()
    if args.json:
        print(json.dumps(out))
        return 0
    lat = out.get("latency_ms")
    # the quick stop acknowledged (EMCY 0x9000) is not a verified standstill: only the host
    # that owns the drives watches their feedback afterwards
    print("E-STOP sent" + (f"; quick stop acknowledged in {lat:.1f} ms" if lat else "")
          + (f" by nodes {out['acknowledged_nodes']}" if "acknowledged_nodes" in out else "")
          + (f"; after the stop: {out['after_stop']}" if out.get("after_stop") else ""))
    return 0


def run_reset(args) -> int:
    mech, cfg = configs(args)
    drives = reset_command(command_run(args, mech, cfg))
    if args.json:
        print(json.dumps({"reset": True, "drives": [d.to_json() for d in drives]}))
    else:
        for d in drives:
            print(d.line())
        print("reset done: e-stop latch cleared on every drive; lifts holding; enable with any "
              "motion command")
    return 0


def run_status(args) -> int:
    """Status of every drive: listened (passive, default) or read by SDO (``--query``)."""
    mech, cfg = configs(args)
    report = status_command(command_run(args, mech, cfg), args.query)
    if args.json:
        print(json.dumps(report.to_json()))
        return 0
    for d in report.drives:
        pos = "?" if d.position is None else f"{d.position:.4f} {d.unit}"
        homed = "?" if d.homed is None else ("homed" if d.homed else "un-homed")
        print(f"{d.joint} node {d.node_id}: NMT {d.nmt}, {d.cia402 or 'state unknown'}, "
              f"{homed}, position {pos}, last fault {d.last_fault or '?'}")
    if report.support_span_error_mm is not None:
        print(f"support span error {report.support_span_error_mm:+.3f} mm")
    if any(d.source == "none" for d in report.drives):
        print("drives in PRE-OPERATIONAL send no PDOs: --query reads them by SDO")
    if report.other_master:
        print(f"another host is driving the bus ({report.other_master})")
    if report.estop_latched:
        print(f"{report.estop_latched}; nothing moves until dockctl reset")
    return 0
