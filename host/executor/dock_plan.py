"""Planning a dock's segments (approach, dock) in the planner child process, ahead of the
motion that needs them: :func:`start_plan` launches the child as soon as the segment's start
pose is known, :func:`take_plan` waits for it, states the plan against the move's time-optimal
bound and records it. :func:`plan_move` is both at once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass

import numpy as np
from dockctl.host.executor.motion import run_stream
from dockctl.host.executor.planner_process import PlannerJob
from dockctl.host.executor.profiles import pose_line_profile
from dockctl.host.executor.session import Session
from dockctl.host.executor.start_check import START_STEP
from dockctl.host.planning import Pose
from dockctl.host.planning.output import plan_document
from dockctl.host.planning.pace import DOCK_FREE_POINTS, Margins, peak_fractions
from dockctl.host.planning.problem import PlannerOptions
from dockctl.host.recording import EventKind


Say = Callable[[str], None]
Bar = Callable[[str, float], AbstractContextManager[Callable[..., None]]]


@contextmanager
def _no_bar(description: str, total: float) -> Iterator[Callable[..., None]]:
    yield lambda *a, **k: None


@dataclass(frozen=True)
class PlannerSettings:
    """How ``dock`` plans (configs/machine.yaml ``planning``, overridden on the command line)."""

    algorithm: str
    population: int
    iterations: int
    seed: int
    t_max_s: float
    select: str  # "margins" (default), "average" (the paper's eq. 31) or "fastest"
    margins: Margins = Margins()


@dataclass(frozen=True)
class PlanFigures:
    """The executed plan against the move's time-optimal bound (plan.json's figures)."""

    bound_s: float
    ratio: float
    select: str
    rule: str
    peak_fractions: dict

    @classmethod
    def of(cls, result, select: str) -> PlanFigures:
        rule = result.margins.describe() if result.margins is not None else select
        return cls(bound_s=result.bound.T_bound_s, ratio=result.ratio, select=select, rule=rule,
                   peak_fractions=peak_fractions(result.selected))

    def to_json(self) -> dict:
        return {"bound_T_s": self.bound_s, "ratio": self.ratio, "select": self.select,
                "rule": self.rule, "peak_fraction_of_limits": dict(self.peak_fractions)}


def start_plan(session: Session, start: Pose, goal: Pose, settings: PlannerSettings,
               select: str, what: str, say: Say = print,
               progress: Callable[[int, int], None] | None = None) -> PlannerJob:
    """Launch the planner child for ``start -> goal`` (it runs while the caller moves)."""
    say(f"planning {what}: {start} -> {goal} (t_max {settings.t_max_s:g} s)")
    return PlannerJob(start, goal, session.mech, settings.algorithm, settings.population,
                      settings.iterations, settings.seed,
                      PlannerOptions(t_max_s=settings.t_max_s, n_free=DOCK_FREE_POINTS),
                      progress=progress,
                      select=select, margins=settings.margins)


def take_plan(session: Session, job: PlannerJob, select: str, what: str, say: Say = print,
              extra: dict | None = None):
    """The child's plan: stated, recorded (with ``extra`` keys added to its document);
    (trajectory, T, figures)."""
    result = job.result()
    point = result.selected
    figures = PlanFigures.of(result, select)
    say(f"{what}: {point.T_total_s:.2f} s = {figures.ratio:.3f} x the time-optimal bound "
        f"{figures.bound_s:.2f} s; rule {select}: {figures.rule}")
    doc = plan_document(result, session.cfg.stream.period_s, 0)
    doc["segment"] = what
    doc["selected_for_execution"] = select
    doc.update(extra or {})
    session.recorder.plan(doc)
    return point.trajectory, point.T_total_s, figures


def plan_move(session: Session, start: Pose, goal: Pose, settings: PlannerSettings,
              select: str, what: str, say: Say = print, bar: Bar = _no_bar,
              extra: dict | None = None):
    """Plan ``start -> goal`` in the planner child process and wait for it (a progress bar
    meanwhile); record the plan; (trajectory, T, figures)."""
    with bar(f"{settings.algorithm} {what}", settings.iterations) as tick:
        job = start_plan(session, start, goal, settings, select, what, say, progress=tick)
        try:
            return take_plan(session, job, select, what, say, extra)
        finally:
            job.cancel()


def at_joints(session: Session, joints: np.ndarray) -> bool:
    """The measured joints are within the start step of ``joints`` (a stream from them
    passes check_stream_start's slot-0 test)."""
    measured = np.asarray(session.axes.positions())
    return bool((np.abs(np.asarray(joints) - measured) <= START_STEP).all())


def within_plan_start(session: Session, current: Pose, start: Pose) -> bool:
    """``current`` is within the plan-start tolerance (configs/machine.yaml) of ``start``."""
    tol = session.cfg.tolerances
    d = np.abs(current.as_array() - start.as_array())
    return bool(np.max(d[:3]) <= tol.plan_start_mm and np.max(d[3:]) <= tol.plan_start_deg)


def onto_plan_start(session: Session, current: Pose, start: Pose, first: np.ndarray) -> None:
    """A plan whose first joints ``first`` are within the plan-start tolerance but not within
    the start step of the measured ones: a short jerk-limited line onto its start pose first,
    never a step into the plan."""
    if at_joints(session, first):
        return
    session.recorder.event(EventKind.MOTION, "approach to the plan's start")
    run_stream(session, pose_line_profile(session, current, start), start, "approach")
