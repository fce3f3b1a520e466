"""One function per verb that moves the machine: open the recording, run a session, report.

The command line parses the words into a :class:`CommandRun` and a checked request, calls one
function here and prints the result. Every function closes the recording however the run ends
(:class:`RecordingGuard`) and returns its path; a recording error after a finished run comes
back in the result (``recording_error``) so that the result is printed before it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dockctl.host.devices.state import MachineState
from dockctl.host.errors import MotionAborted
from dockctl.host.executor.config import MachineConfig
from dockctl.host.executor.dock import DockRequest, dock
from dockctl.host.executor.home import bring_up, home
from dockctl.host.executor.jog import jog_joint, jog_pose
from dockctl.host.executor.motion import measured_pose
from dockctl.host.executor.requests import JogRequest
from dockctl.host.executor.session import Session
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.recording import RecordingError, RecordingMetadata, default_recording_path
from dockctl.host.recording.live import open_live_recording
from dockctl.host.transport.bus import BusConfig
from dockctl.protocol.joints import JOINTS

Say = Callable[[str], None]


class RecordingGuard:
    """Close the recording however the command ends, never masking why it ended.

    A recording error (a full disk) while a motion is being aborted is reported on its own
    line first (``report``) and the abort (exit 3) stays the last line; after a command that
    finished, the error is kept in :attr:`error` for the caller to raise after the result.
    """

    def __init__(self, rec, report: Say) -> None:
        self.rec = rec
        self.path = str(rec.path)
        self.report = report
        self.error: RecordingError | None = None

    def __enter__(self) -> RecordingGuard:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.rec.close()
        except RecordingError as err:
            if exc is not None:
                self.report(f"dockctl: {err}")
            else:
                self.error = err
        if exc is not None and not sum(self.rec.message_counts().values()):
            # refused before anything was recorded (no bus, bad port): leave no empty file
            Path(self.rec.path).unlink(missing_ok=True)


@dataclass(frozen=True)
class CommandRun:
    """Where and how one command runs.

    Attributes:
        bus: the bus (or embedded). cfg, mech: the machine and mechanism configurations.
        record_path: the recording (None: recordings/<UTC timestamp>-<verb>.mcap).
        live: ``--live`` address (None: no live view). command_line: recorded with the run.
        drive_config: virtual drive configuration (embedded backend only).
        say: progress lines. alarm: a line no operator may miss (a lift not held).
        report: a recording error beside an abort.
    """

    bus: BusConfig
    cfg: MachineConfig
    mech: Mechanism
    say: Say
    alarm: Say
    report: Say
    record_path: str | None = None
    live: str | None = None
    command_line: tuple[str, ...] = ()
    drive_config: str | None = None

    def recording(self, verb: str, notes: dict) -> RecordingGuard:
        """The run's recording (``--live``: the server starts first: a busy port is exit 4
        before any file or motion; a slow viewer never delays the recorder)."""
        path = Path(self.record_path) if self.record_path else default_recording_path(verb)
        meta = RecordingMetadata(verb=verb, config={"machine": self.cfg, "mechanism": self.mech},
                                 command_line=self.command_line, notes=notes)
        return RecordingGuard(open_live_recording(path, meta, self.live), self.report)

    def session(self, rec=None) -> Session:
        s = Session(self.bus, self.cfg, self.mech, rec, backend_config=self.drive_config)
        s.alarm = self.alarm
        return s


@dataclass(frozen=True)
class RunResult:
    """A command's result (``to_json`` fields) with its recording and its recording error."""

    fields: dict[str, Any]
    recording: str | None = None
    recording_error: RecordingError | None = field(default=None, compare=False)
    detail: Any = field(default=None, compare=False)  # what the fields were taken from

    def to_json(self) -> dict[str, Any]:
        return dict(self.fields, recording=self.recording) if self.recording else \
            dict(self.fields)

    def check(self) -> None:
        """Raise the recording's error, if it had one."""
        if self.recording_error is not None:
            raise self.recording_error


def positions_dict(values: Sequence[float]) -> dict[str, float]:
    return {f"{j.name}_{j.unit}": float(v) for j, v in zip(JOINTS, values, strict=True)}


def home_command(run: CommandRun, joints: Sequence[int] | None) -> RunResult:
    """``dockctl home``: connect, enable, home (all or ``joints``), then go to zero."""
    with run.recording("home", {"bus": run.bus.describe()}) as guard:
        with run.session(guard.rec) as s:
            s.connect()
            s.enable()
            done = home(s, joints, progress=run.say)
            positions = s.axes.positions()
    return RunResult({"homed": done, "positions": positions_dict(positions)}, guard.path,
                     guard.error)


def jog_command(run: CommandRun, request: JogRequest, want_home: bool) -> RunResult:
    """``dockctl jog``: bring up (home if asked), jog a joint alone or a pose axis."""
    with run.recording("jog", {"bus": run.bus.describe()}) as guard:
        with run.session(guard.rec) as s:
            bring_up(s, want_home, say=run.say)
            if s.machine.state is not MachineState.HOMED:
                raise MotionAborted("jog refused: machine is not homed (run dockctl home)")
            if request.joint is not None:
                jog_joint(s, request.joint, request.delta)
            else:
                jog_pose(s, request.axis, request.delta)
            pose, _ = measured_pose(s)
            positions = s.axes.positions()
    return RunResult({"pose": pose.as_array().tolist(), "positions": positions_dict(positions)},
                     guard.path, guard.error, detail=pose)


def dock_command(run: CommandRun, request: DockRequest, bar) -> RunResult:
    """``dockctl dock``: plan from the measured pose (or a plan), stream, verify."""
    notes = {"bus": run.bus.describe(), "goal_pose": request.goal.as_array().tolist()}
    with run.recording("dock", notes) as guard:
        with run.session(guard.rec) as s:
            summary = dock(s, request, say=run.say, bar=bar)
    return RunResult(summary.to_json(), guard.path, guard.error, detail=summary)


def fit_for_dock(mech: Mechanism, cfg: MachineConfig, goal_from: str):
    """``dock --goal-from FILE``: the measurement found and fitted (refusals exit 2 before the
    bus opens); returns the fit and its poses."""
    from dockctl.host.configuration.files import find_config
    from dockctl.host.executor.fit_dock import fit_options
    from dockctl.host.fitting import dock_from_measurement

    measurement = find_config(f"measurements/{Path(goal_from).name}", goal_from,
                              option="goal-from").path  # as given, ./configs/, packaged
    return dock_from_measurement(measurement, mech, fit_options(cfg.fitting))


def dock_from_fit_command(run: CommandRun, fitted, goal_from: str, planner, want_home: bool,
                          bar) -> RunResult:
    """``dockctl dock --goal-from FILE``: dock to the fitted standoff pose, then insert."""
    from dockctl.host.executor.fit_dock import FitDockRequest, dock_from_fit

    fit, poses = fitted
    notes = {"bus": run.bus.describe(), "goal_from": str(goal_from)}
    with run.recording("dock", notes) as guard:
        with run.session(guard.rec) as s:
            summary = dock_from_fit(s, FitDockRequest(fit, poses, planner, want_home),
                                    say=run.say, bar=bar)
    return RunResult(summary.to_json(), guard.path, guard.error, detail=summary)


def replay_command(run: CommandRun, plan, source: str, want_home: bool) -> RunResult:
    """``dockctl replay FILE --execute``: stream a recording's setpoints again.

    ``plan`` comes from :func:`dockctl.host.executor.replay.load_replay`, which checks
    everything the recording holds before any bus is opened: a foreign or truncated recording,
    or setpoints that break a limit or do not end at rest, are refused (exit 2) before homing.

    Raises:
        InputError: the machine not at the start.
        MotionAborted: not homed, or E-STOP during the replay.
    """
    from dockctl.host.executor.replay import execute_replay

    notes = {"bus": run.bus.describe(), "source": source, "rate": plan.rate}
    with run.recording("replay", notes) as guard:
        with run.session(guard.rec) as s:
            bring_up(s, want_home, say=run.say)
            result = execute_replay(s, plan, say=run.say)
    return RunResult({"segments": result.segments, "duration_s": result.duration_s,
                      "rate": result.rate}, guard.path, guard.error)


def align_command(run: CommandRun, measure: str, settings, want_home: bool) -> RunResult:
    """``dockctl align``: bring up, then measure (``measure``), fit and jog until within
    tolerance; ``detail`` is the :class:`~dockctl.host.fitting.AlignResult`."""
    from dockctl.host.executor.align import align_measured

    with run.recording("align", {"bus": run.bus.describe(), "measure": measure}) as guard:
        with run.session(guard.rec) as s:
            result = align_measured(s, measure, settings, Path(guard.path).with_suffix(""),
                                    run.cfg.fitting.measure_timeout_s, want_home, say=run.say)
    return RunResult(result.to_json(), guard.path, guard.error, detail=result)


def reset_command(run: CommandRun) -> list:
    """``dockctl reset``: leave E-STOP on every drive (lifts holding); one row per drive."""
    with run.session() as s:
        return s.reset()


def status_command(run: CommandRun, query: bool):
    """``dockctl status``: every drive listened to (or read by SDO with ``query``)."""
    from dockctl.host.executor.status import status_report

    with run.session() as s:
        return status_report(s.axes, s.mech, query=query)
