"""Run the planner in a separate process while the session's threads keep running.

docs/testing.md: one CPU-bound Python thread pushes the other threads' wake-ups to the 5 ms GIL switch
interval and beyond; planning in the process that produces the host heartbeat (and, embedded,
runs the virtual drives) starves both — the drives see the host heartbeat lost. So the
optimiser runs in a child interpreter (``python -m dockctl.host.executor.planner_process``): the
arguments go in as a pickle on stdin, progress comes back as lines on stderr, the result (or
the exception) as a pickle on stdout. A plain child process, not multiprocessing's spawn,
so the caller's ``__main__`` is never re-imported.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
import threading
from collections.abc import Callable

from dockctl.host.errors import PlanningError
from dockctl.host.executor.priority import LOW_PRIORITY_LAUNCH, lower_priority
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.planning.pace import Margins
from dockctl.host.planning.plan import PlanResult, plan
from dockctl.host.planning.pose import Pose
from dockctl.host.planning.problem import PlannerOptions

_PROGRESS = "dockctl-progress"


def plan_in_subprocess(start: Pose, goal: Pose, mechanism: Mechanism, algorithm: str,
                       population: int, iterations: int, seed: int, options: PlannerOptions,
                       progress: Callable[[int, int], None] | None = None,
                       select: str = "average", margins: Margins | None = None) -> PlanResult:
    """:func:`dockctl.host.planning.plan.plan` in a child process (same arguments, same result).

    Raises:
        whatever ``plan`` raises (ReachError, PlanningError, InputError), re-raised here;
        PlanningError if the child dies.
    """
    args = (start, goal, mechanism, algorithm, population, iterations, seed, options, select,
            margins)
    launch = LOW_PRIORITY_LAUNCH.format(module="dockctl.host.executor.planner_process")
    proc = subprocess.Popen([sys.executable, "-c", launch],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    errors: list[str] = []

    def read_progress() -> None:
        for raw in proc.stderr:
            line = raw.decode(errors="replace").rstrip()
            parts = line.split()
            if len(parts) == 3 and parts[0] == _PROGRESS:
                if progress is not None:
                    progress(int(parts[1]), int(parts[2]))
            elif line:
                errors.append(line)
    reader = threading.Thread(target=read_progress, name="planner-progress", daemon=True)
    reader.start()
    try:
        proc.stdin.write(pickle.dumps(args))
        proc.stdin.close()
        out = proc.stdout.read()  # blocking read: the GIL is free for the session's threads
        proc.wait()
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    finally:
        reader.join(timeout=1.0)
    if proc.returncode != 0 or not out:
        tail = errors[-1] if errors else f"exit code {proc.returncode}"
        raise PlanningError(f"planner process failed: {tail}")
    ok, value = pickle.loads(out)
    if not ok:
        raise value
    return value


def _child() -> int:
    lower_priority()  # the optimiser must never take the CPU from the motion process
    args = pickle.loads(sys.stdin.buffer.read())

    def tick(t: int, total: int, n_eval: int) -> None:
        print(f"{_PROGRESS} {t} {total}", file=sys.stderr, flush=True)
    try:
        result = (True, plan(*args[:7], options=args[7], progress=tick, select=args[8],
                             margins=args[9]))
    except Exception as err:  # sent back and re-raised in the parent
        result = (False, err)
    sys.stdout.buffer.write(pickle.dumps(result))
    sys.stdout.buffer.flush()
    return 0


if __name__ == "__main__":
    sys.exit(_child())
