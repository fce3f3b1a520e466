"""Run the planner in a separate process while the session's threads keep running.

docs/testing.md: one CPU-bound Python thread pushes the other threads' wake-ups to the 5 ms GIL switch
interval and beyond; planning in the process that produces the host heartbeat (and, embedded,
runs the virtual drives) starves both — the drives see the host heartbeat lost. So the
optimiser runs in a child interpreter (:class:`PlannerJob`: started when the start pose is
known, taken when the motion needs it) (``python -m dockctl.host.executor.planner_process``): the
arguments go in as a pickle on stdin, progress comes back as lines on stderr, the result (or
the exception) as a pickle on stdout. A plain child process, not multiprocessing's spawn,
so the caller's ``__main__`` is never re-imported.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
import threading
import time
from collections.abc import Callable

from dockctl.host.errors import PlanningError
from dockctl.host.executor.priority import LOW_PRIORITY_LAUNCH, lower_priority
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.planning.pace import Margins
from dockctl.host.planning.plan import PlanResult, plan
from dockctl.host.planning.pose import Pose
from dockctl.host.planning.problem import PlannerOptions

_PROGRESS = "dockctl-progress"


class PlannerJob:
    """:func:`dockctl.host.executor.planner_process.plan_in_subprocess`, started now and
    taken later: the child plans while the caller homes, approaches or streams.

    Attributes:
        started_s, finished_s: monotonic times the child was started and its answer was in.
    """

    def __init__(self, start: Pose, goal: Pose, mechanism: Mechanism, algorithm: str,
                 population: int, iterations: int, seed: int, options: PlannerOptions,
                 progress: Callable[[int, int], None] | None = None,
                 select: str = "average", margins: Margins | None = None) -> None:
        self.start, self.goal = start, goal
        args = (start, goal, mechanism, algorithm, population, iterations, seed, options,
                select, margins)
        launch = LOW_PRIORITY_LAUNCH.format(module="dockctl.host.executor.planner_process")
        self.started_s = time.monotonic()
        self.finished_s: float | None = None
        # a session (and autogroup) of its own: docs in host/executor/priority.py
        self._proc = subprocess.Popen([sys.executable, "-c", launch], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      start_new_session=True)
        self._errors: list[str] = []
        self._out = b""
        self._progress = progress
        self._reader = threading.Thread(target=self._read_progress, name="planner-progress",
                                        daemon=True)
        self._reader.start()
        self._collector = threading.Thread(target=self._collect, name="planner-result",
                                           daemon=True)
        try:
            self._proc.stdin.write(pickle.dumps(args))
            self._proc.stdin.close()
        except BaseException:
            self.cancel()
            raise
        self._collector.start()

    def _read_progress(self) -> None:
        for raw in self._proc.stderr:
            line = raw.decode(errors="replace").rstrip()
            parts = line.split()
            if len(parts) == 3 and parts[0] == _PROGRESS:
                if self._progress is not None:
                    self._progress(int(parts[1]), int(parts[2]))
            elif line:
                self._errors.append(line)

    def _collect(self) -> None:
        self._out = self._proc.stdout.read()  # blocking read: the GIL is free meanwhile
        self._proc.wait()
        self.finished_s = time.monotonic()

    @property
    def planning_s(self) -> float | None:
        """How long the child took (None while it runs)."""
        return None if self.finished_s is None else self.finished_s - self.started_s

    def result(self) -> PlanResult:
        """Wait for the child's answer.

        Raises:
            whatever ``plan`` raised in the child; PlanningError if the child died.
        """
        try:
            while self._collector.is_alive():
                self._collector.join(timeout=0.1)
        except BaseException:
            self.cancel()
            raise
        self._reader.join(timeout=1.0)
        proc = self._proc
        if proc.returncode != 0 or not self._out:
            tail = self._errors[-1] if self._errors else f"exit code {proc.returncode}"
            raise PlanningError(f"planner process failed: {tail}")
        ok, value = pickle.loads(self._out)
        if not ok:
            raise value
        return value

    def cancel(self) -> None:
        """Stop the child (a motion that will not use the plan). Idempotent."""
        if self._proc.poll() is None:
            self._proc.kill()
        self._proc.wait()


def plan_in_subprocess(start: Pose, goal: Pose, mechanism: Mechanism, algorithm: str,
                       population: int, iterations: int, seed: int, options: PlannerOptions,
                       progress: Callable[[int, int], None] | None = None,
                       select: str = "average", margins: Margins | None = None) -> PlanResult:
    """:func:`dockctl.host.planning.plan.plan` in a child process (same arguments, same result).

    Raises:
        whatever ``plan`` raises (ReachError, PlanningError, InputError), re-raised here;
        PlanningError if the child dies.
    """
    return PlannerJob(start, goal, mechanism, algorithm, population, iterations, seed, options,
                      progress, select, margins).result()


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
