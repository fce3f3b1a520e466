"""After a stop: bring the drives' feedback back, release what need not hold, judge every joint.

The e-stop (docs/protocol.md §11) leaves the drives in PRE-OPERATIONAL, where no PDO flows. To
see what each joint does afterwards the host sends NMT Start (``000#0100``): the drives
report again (TPDO1 every period, TPDO2 on change) in whatever CiA 402 state the stop left
them — QUICK STOP ACTIVE, FAULT, SWITCH ON DISABLED —, nothing is enabled, and setpoints are
discarded outside OPERATION ENABLED. Then, on frame time:

1. wait until every drive has settled (the quick-stop ramp ended, the brake reported engaged);
2. disable the joints that need not hold (``stop.hold_after_stop`` false), by SDO;
3. watch every joint's feedback for ``stop.hold_window_s`` and judge it
   (:mod:`dockctl.host.executor.hold`): held by torque, held by brake, still (released),
   NOT HELD with its speed, or NOT VERIFIED.
"""

from __future__ import annotations

import logging

from dockctl.host.errors import MotionAborted
from dockctl.host.executor.hold import (
    HoldVerdict,
    HoldWatch,
    hold_summary,
    lift_alarm,
    observe_holds,
)
from dockctl.host.executor.hold_sdo import sdo_hold
from dockctl.host.recording import EventKind
from dockctl.host.transport.bus_clock import wall_time_s
from dockctl.protocol.frames import NmtCommandSpecifier
from dockctl.protocol.joints import JOINTS

logger = logging.getLogger(__name__)

#: frame time a drive may take to end its quick-stop ramp (from 20 mm/s at 50 mm/s²: 0.4 s)
SETTLE_TIMEOUT_S = 5.0
#: after the release, frame time for a just-disabled drive's brake to report engaged
RELEASE_SETTLE_S = 1.0


def is_lift(cfg, j: int) -> bool:
    """A joint that must not drop: it carries the segment or is configured to hold."""
    return JOINTS[j].carries_load or cfg.stop.hold_after_stop[j]


def _watches(axes, cfg, window_s: float) -> list[HoldWatch]:
    st = cfg.stop
    return [HoldWatch(d.joint, d.unit, st.still_deg if d.unit == "deg" else st.still_mm,
                      window_s, d.brake_engage_s if d.brake_fitted else None, is_lift(cfg, j))
            for j, d in enumerate(axes.drives)]


def verify_stop(axes, cfg, clock, forged: frozenset[str] = frozenset()
                ) -> tuple[list[str], list[HoldVerdict]]:
    """NMT start, settle, release the joints not held, then judge each joint's hold.

    Args:
        axes: the connected drives.
        cfg: the machine configuration (``stop`` section).
        clock: the link's bus clock.
        forged: joints whose TPDO1 had a second producer: judged on SDO uploads instead
            (:mod:`.hold_sdo`).

    Returns:
        (the joints disabled, one verdict per joint in joint order).
    """
    backlog_s = cfg.monitors.receive_backlog_limit_s
    after_s = wall_time_s()
    axes.nmt(NmtCommandSpecifier.START)  # the drives report again; no CiA 402 state changes
    alive = [axes.alive(d) for d in axes.drives]
    drives = [d for d, a in zip(axes.drives, alive, strict=True) if a]
    settle = [w for w, a in zip(_watches(axes, cfg, 0.0), alive, strict=True) if a]
    if drives:
        observe_holds(drives, settle, after_s, clock, SETTLE_TIMEOUT_S,
                      SETTLE_TIMEOUT_S + backlog_s + 1.0)
    released = axes.disable(hold=cfg.stop.hold_after_stop)
    after_s = wall_time_s()
    window_s = cfg.stop.hold_window_s
    watches = _watches(axes, cfg, window_s)
    verdicts = observe_holds(axes.drives, watches, after_s, clock,
                             RELEASE_SETTLE_S, RELEASE_SETTLE_S + window_s + backlog_s + 1.0)
    verdicts = [sdo_hold(d, node, w) if d.joint in forged else v
                for d, node, w, v in zip(axes.drives, axes.nodes, watches, verdicts, strict=True)]
    for v in verdicts:
        logger.info("after the stop: %s", v.text())
    return released, verdicts


def brake_warnings(axes, cfg) -> list[str]:
    """One line per lift the host cannot count on a holding brake for (read at connect)."""
    return [f"{d.joint} has no holding brake (0x2050:01 = 0): if its drive loses torque "
            "(a fault, a reset, a power loss) the segment's weight drives it down"
            for j, d in enumerate(axes.drives) if is_lift(cfg, j) and not d.brake_fitted]


def record_stop(recorder, verdicts: list[HoldVerdict], missing: list[str], earlier: bool,
                latency_s: float, released: list[str], connected: bool = True) -> str | None:
    """The e-stop event: "all drives stopped" only if every joint was verified still, else
    what was not (and which drives never reported); a warning per joint not verified still.

    Returns:
        The lift alarm (upper case), or None.
    """
    for v in verdicts:
        if not v.still:
            recorder.event(EventKind.WARNING, f"after the stop: {v.text()}", joint=v.joint)
    parts = [f"no e-stop report from {', '.join(missing)}"] if missing else []
    parts += [v.text() for v in verdicts if not v.still]
    if not connected:
        parts.append("drives not connected: nothing verified")
    if parts:
        reason = "; ".join(parts)
    elif earlier:
        reason = "all drives stopped (on an e-stop already on the bus)"
    else:
        reason = "all drives stopped"
    recorder.event(EventKind.ESTOP, reason,
                   latency_ms=None if missing or earlier else latency_s * 1000.0,
                   disabled=released, holding=[v.joint for v in verdicts if v.held],
                   not_held=[v.joint for v in verdicts if not v.still],
                   joints={v.joint: v.to_json() for v in verdicts},
                   summary=hold_summary(verdicts))
    return lift_alarm(verdicts)


def stop_error(text: str, verdicts: list[HoldVerdict]) -> MotionAborted:
    """``text`` with what held each joint after the stop; a lift not held leads it in upper
    case and is the error's ``alarm`` (the CLI prints it first and last)."""
    if verdicts:
        text = f"{text}; after the stop: {hold_summary(verdicts)}"
    alarm = lift_alarm(verdicts)
    err = MotionAborted(f"{alarm}. {text}" if alarm else text)
    err.alarm = alarm
    return err
