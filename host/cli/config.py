"""``dockctl config init [DIR]``: editable copies of the packaged default configs."""

from __future__ import annotations

import argparse

from dockctl.host.configuration.files import WORKING_DIRECTORY_FOLDER, init_configs


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``config`` sub-command."""
    p = subparsers.add_parser(
        "config", help="write editable copies of the default configs",
        description="Configuration files are looked up on the command line, then in ./configs/ "
        "of the working directory, then among the packaged defaults.",
    )
    verbs = p.add_subparsers(dest="config_command", required=True, metavar="ACTION")
    init = verbs.add_parser(
        "init", help="copy every packaged default into DIR (default ./configs), never overwriting"
    )
    init.add_argument("directory", nargs="?", default=WORKING_DIRECTORY_FOLDER, metavar="DIR")
    init.set_defaults(func=run_config_init)


def run_config_init(args: argparse.Namespace) -> int:
    """Run ``dockctl config init``."""
    for path in init_configs(args.directory):
        print(path)
    return 0
