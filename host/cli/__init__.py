"""dockctl plans and drives the docking of a cylindrical segment on the dual 2-PPPR mechanism.

It plans a jerk-limited trajectory from the current pose to a goal, streams it to the eight
CANopen drives (J1-J8), watches every drive and stops them all at once on any fault, and records
each run to an MCAP file you can replay, compare, export as a CAN log or open in Foxglove.

Start with:
  dockctl config init                          copy the default configs into ./configs to edit
  dockctl plan --scenario configs/scenarios/demo.yaml --out out/demo
                                               plan a dock offline (profile, figures)
  dockctl dock --goal 480,144,1216,0,0.1,0     home, plan from the measured pose and dock

With no bus options every command runs on eight embedded virtual drives (no hardware). Configs
come from the command line, else ./configs/, else the packaged defaults; recordings go to
./recordings/. Exit codes: 0 done, 2 bad input, 3 motion aborted, 4 bus or drive not reachable.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
import threading
from importlib.metadata import PackageNotFoundError, entry_points, version

from dockctl.host.configuration.files import forget_resolved_configs, resolved_configs_line
from dockctl.host.errors import DockctlError, MotionAborted

COMMAND_MODULES = (
    "dockctl.host.cli.plan",
    "dockctl.host.cli.motion",
    "dockctl.host.cli.drives",
    "dockctl.host.cli.replay",
    "dockctl.host.cli.fit",
    "dockctl.host.cli.study",
    "dockctl.host.cli.config",
    "dockctl.host.cli.align",
)


#: Verbs that command the drives: they run at raised priority (host/executor/priority.py).
MOTION_VERBS = frozenset({"home", "jog", "dock", "estop", "reset", "replay", "align"})


def _version() -> str:
    """The installed distribution's version (importlib.metadata), else the source's."""
    try:
        return version("dockctl")
    except PackageNotFoundError:  # pragma: no cover - running from an uninstalled checkout
        from dockctl.host import __version__

        return __version__


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every available sub-command."""
    parser = argparse.ArgumentParser(
        prog="dockctl", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"dockctl {_version()}")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more logging (-vv: DEBUG)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name != name:  # a real missing dependency is a bug, not an absent verb
                raise
            continue
        module.register(sub)
    for ep in entry_points(group="dockctl.commands"):
        ep.load()(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; expected errors become one line on stderr and their exit code."""
    # docs/testing.md: the default 5 ms GIL switch interval delays the heartbeat, receive and (when
    # embedded) drive threads behind any CPU-bound work; 0.5 ms keeps them near their period.
    sys.setswitchinterval(0.0005)
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    forget_resolved_configs()
    try:
        if args.command in MOTION_VERBS:
            from dockctl.host.executor.priority import raised_priority

            _install_stop_signals()

            with raised_priority():
                code = int(args.func(args) or 0)
        else:
            code = int(args.func(args) or 0)
    except MotionAborted as err:
        if err.alarm:  # a lift not held: first and last line of what the command ends with
            print(f"dockctl {args.command}: {err.alarm}", file=sys.stderr)
        _print_configs(args.command)
        print(f"dockctl {args.command}: {err}", file=sys.stderr)
        return err.exit_code
    except DockctlError as err:  # bad input or no bus: one line, nothing else
        print(f"dockctl {args.command}: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"dockctl {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # a plugin's (the embedded drives') error with an exit code
        code = _plugin_exit_code(err)
        if code is None:
            raise
        print(f"dockctl {args.command}: {err}", file=sys.stderr)
        return code
    _print_configs(args.command)
    return code


def _interrupt(signum: int, frame) -> None:  # noqa: ARG001
    raise KeyboardInterrupt(f"signal {signum}")


def _install_stop_signals() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt (a motion's E-STOP), however the process was
    started: a shell starts a script's background job with SIGINT ignored, and Python keeps an
    ignored SIGINT ignored unless a handler is installed explicitly. Only the main thread may
    install handlers (and only it receives signals): a caller that runs ``main`` in another
    thread (an embedding program, a test) keeps its own."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _interrupt)


def _plugin_exit_code(err: Exception) -> int | None:
    """The exit code an error of one of our plugins (``dockctl.backends``, e.g. the virtual
    drives' ConfigError) declares, or None: those packages may not share host's error tree."""
    code = getattr(type(err), "exit_code", None)
    ours = type(err).__module__.startswith("dockctl.")
    return code if ours and isinstance(code, int) and not isinstance(code, bool) else None


def _print_configs(command: str) -> None:
    """One stderr line naming the config files the run read (also in the recording)."""
    used = resolved_configs_line()
    if used:
        print(f"dockctl {command}: {used}", file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
