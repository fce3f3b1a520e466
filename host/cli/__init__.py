"""The operator CLI ``dockctl``: one argparse sub-command per verb.

Each module in ``COMMAND_MODULES`` exposes ``register(subparsers)`` and sets ``func`` on its
parser; plugins (for example ``dockctl virtual-axes`` from ``virtual_axes``) come in through the
``dockctl.commands`` entry-point group, so host/ never imports virtual_axes/.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from importlib.metadata import entry_points

from dockctl.host import __version__
from dockctl.host.errors import DockctlError

COMMAND_MODULES = (
    "dockctl.host.cli.plan",
    "dockctl.host.cli.machine",
    "dockctl.host.cli.replay",
    "dockctl.host.cli.fit",
    "dockctl.host.cli.study",
)


#: Verbs that command the drives: they run at raised priority (host/executor/priority.py).
MOTION_VERBS = frozenset({"home", "jog", "dock", "estop", "reset", "replay"})


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every available sub-command."""
    parser = argparse.ArgumentParser(prog="dockctl", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"dockctl {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-vv: DEBUG)")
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
    try:
        if args.command in MOTION_VERBS:
            from dockctl.host.executor.priority import raised_priority

            with raised_priority():
                return int(args.func(args) or 0)
        return int(args.func(args) or 0)
    except DockctlError as err:
        print(f"dockctl {args.command}: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"dockctl {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
