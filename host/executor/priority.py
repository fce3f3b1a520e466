"""Process priority: the motion process above ordinary load, the planner below it.

A dock shares the machine with other programs (a load of 2.5-5 on two cores is ordinary).
The host's receive, heartbeat and streaming threads must get the CPU when a frame arrives; the
optimiser, which runs in a child process, must never take it from them. Where the OS allows it
the motion process runs under the real-time round-robin policy, otherwise at a negative nice
value. Threads inherit the policy (which is why ``SCHED_RESET_ON_FORK`` is not used: on Linux it
resets new threads too); the planner child is started through :data:`LOW_PRIORITY_LAUNCH`, which
lowers itself to ``SCHED_IDLE`` / nice 19 before it imports anything. Each says what it got in
the log.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager

logger = logging.getLogger(__name__)

#: Real-time priority of the motion process (1..99; low: above every normal process, below
#: the kernel's own real-time threads).
RT_PRIORITY = 10
NICE_RAISED = -10

#: ``python -c`` code that drops to the lowest priority, then runs a module as ``__main__``
#: (format with ``module=``): a child of the raised motion process must not start raised.
LOW_PRIORITY_LAUNCH = (
    "import os, runpy\n"
    "try:\n    os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))\n"
    "except (AttributeError, OSError):\n    pass\n"
    "try:\n    os.setpriority(os.PRIO_PROCESS, 0, 19)\n"
    "except (AttributeError, OSError):\n    pass\n"
    "runpy.run_module({module!r}, run_name='__main__', alter_sys=True)\n"
)


def raise_priority() -> str:
    """Raise this process (its current and future threads) as far as allowed; say how far."""
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(RT_PRIORITY))
        got = f"real-time round-robin priority {RT_PRIORITY}"
    except (AttributeError, OSError):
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
    """Lower this process below every normal one (the planner child); say how far."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        got = "SCHED_IDLE"
    except (AttributeError, OSError):
        got = "normal policy"
    try:
        os.setpriority(os.PRIO_PROCESS, 0, 19)
        got += ", nice 19"
    except (AttributeError, OSError):
        pass
    logger.info("planner process at %s", got)
    return got
