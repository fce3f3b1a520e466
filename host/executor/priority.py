"""Process priority: the motion process above ordinary load, the planner below it.

A dock shares the machine with other programs (a load of 2.5-5 on two cores is ordinary).
The host's receive, heartbeat and streaming threads must get the CPU when a frame arrives; the
optimiser, which runs in a child process, must never take it from them. Where the OS allows it
the motion process runs at nice -10 (ten times the CPU weight of a normal process: it wakes
ahead of CPU hogs and keeps most of a core beside three of them); the planner child is started
through :data:`LOW_PRIORITY_LAUNCH`, which lowers itself to nice 5 before it imports anything:
below the motion process, yet not starved by ordinary load (at ``SCHED_IDLE`` a 30 x 20 plan took
25 s beside other jobs). Threads inherit the nice value.

On Linux with autogrouping (``/proc/sys/kernel/sched_autogroup_enabled`` = 1, the default of
most desktop and server kernels) a nice value only ranks the threads of one session against each
other: every session (a terminal, a service) gets an equal share first. Three CPU hogs started
in another terminal then still take three quarters of the machine from a nice -10 dock
(measured: 146 ms worst wake-up latency beside three hogs, 32 ms with the autogroup raised
too, docs/testing.md). So the motion process also raises its session's autogroup
(``/proc/self/autogroup``) to the same nice for the duration of the motion and puts the old
value back afterwards. The planner child is started in a session of its own
(``start_new_session``: its own autogroup, at nice 0, an ordinary session's share): it plans
while the machine homes and approaches, and inside the motion's autogroup its CPU time would be
charged to the motion's share, delaying the drive and heartbeat threads' wake-ups against
other sessions. (Lowering that autogroup to nice 5 too starved it: a dock's plan took 114 s
beside sessions raised to nice -10, against 53 s inside the motion's autogroup.)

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


AUTOGROUP = "/proc/self/autogroup"


def autogroup_nice() -> int | None:
    """This session's autogroup nice (None where the kernel has no autogroups)."""
    try:
        with open(AUTOGROUP) as f:
            return int(f.read().split()[-1])  # "/autogroup-286 nice 0"
    except (OSError, ValueError, IndexError):
        return None


def set_autogroup_nice(nice: int) -> bool:
    """Set this session's autogroup nice; False where not possible or not permitted."""
    try:
        with open(AUTOGROUP, "w") as f:
            f.write(str(nice))
        return True
    except OSError:
        return False


def raise_priority() -> str:
    """Raise this process (its current and future threads), and its session's autogroup, as
    far as allowed; say how far."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, NICE_RAISED)
        got = f"nice {NICE_RAISED}"
    except (AttributeError, OSError):
        got = "normal priority (raising it is not permitted here)"
    if autogroup_nice() is not None:
        got += (f", autogroup nice {NICE_RAISED}" if set_autogroup_nice(NICE_RAISED)
                else ", autogroup unchanged (not permitted)")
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
    old_group = autogroup_nice()
    try:
        yield raise_priority()
    finally:
        try:
            os.sched_setscheduler(0, old_policy, old_param)
            os.setpriority(os.PRIO_PROCESS, 0, old_nice)
        except OSError as err:  # pragma: no cover - lowering is always permitted
            logger.warning("could not restore the priority: %s", err)
        if old_group is not None and autogroup_nice() != old_group:
            set_autogroup_nice(old_group)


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
