"""Process priority: the motion process above ordinary load, the planner below it.

A dock shares the machine with other programs (a load of 2.5-5 on two cores is ordinary).
The host's receive, heartbeat and streaming threads must get the CPU when a frame arrives; the
optimiser, which runs in a child process, must never take it from them. Where the OS allows it
the motion process runs at nice -10 (ten times the CPU weight of a normal process: it wakes
ahead of CPU hogs and keeps most of a core beside three of them); the planner child is started
through :data:`LOW_PRIORITY_LAUNCH`, which lowers itself to nice 5 before it imports anything:
below the motion process, yet not starved by ordinary load (at ``SCHED_IDLE`` a 30 x 20 plan took
25 s beside other jobs). Threads inherit the nice value.

The real-time round-robin policy was measured and rejected: with more than one real-time
process on two cores (the host, the drive process, a second dockctl) a CPU-bound real-time
thread delays the others by whole 100 ms time slices, and the drives saw the host heartbeat
lost while the host waited for the result of a plan. Each process says what it got in the log.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager

logger = logging.getLogger(__name__)

NICE_RAISED = -10
NICE_PLANNER = 5

#: ``python -c`` code that drops to the lowest priority, then runs a module as ``__main__``
#: (format with ``module=``): a child of the raised motion process must not start raised.
LOW_PRIORITY_LAUNCH = (
    "import os, runpy\n"
    f"try:\n    os.setpriority(os.PRIO_PROCESS, 0, {NICE_PLANNER})\n"
    "except (AttributeError, OSError):\n    pass\n"
    "runpy.run_module({module!r}, run_name='__main__', alter_sys=True)\n"
)


def raise_priority() -> str:
    """Raise this process (its current and future threads) as far as allowed; say how far."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, NICE_RAISED)
        got = f"nice {NICE_RAISED}"
    except (AttributeError, OSError):
        got = "normal priority (raising it is not permitted here)"
    logger.info("motion process at %s", got)
    return got


@contextmanager
def raised_priority() -> Iterator[str]:
    """Run a motion at raised priority (:func:`raise_priority`), then restore the old one.

    Threads started inside (bus receive, heartbeat, embedded drives) inherit the raised
    priority and end with the motion's session.
    """
    try:
        old_policy = os.sched_getscheduler(0)
        old_param = os.sched_getparam(0)
        old_nice = os.getpriority(os.PRIO_PROCESS, 0)
    except (AttributeError, OSError):
        yield raise_priority()
        return
    try:
        yield raise_priority()
    finally:
        try:
            os.sched_setscheduler(0, old_policy, old_param)
            os.setpriority(os.PRIO_PROCESS, 0, old_nice)
        except OSError as err:  # pragma: no cover - lowering is always permitted
            logger.warning("could not restore the priority: %s", err)


def lower_priority() -> str:
    """Lower this process below the motion process (the planner child); say how far."""
    try:
        if os.getpriority(os.PRIO_PROCESS, 0) < NICE_PLANNER:
            os.setpriority(os.PRIO_PROCESS, 0, NICE_PLANNER)
        got = f"nice {os.getpriority(os.PRIO_PROCESS, 0)}"
    except (AttributeError, OSError):
        got = "normal priority"
    logger.info("planner process at %s", got)
    return got
