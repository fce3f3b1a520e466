"""Building the CLI parser must not import the optimisers' heavy dependencies: every dockctl
verb (including the operator's e-stop) pays for what host.cli.plan imports at module level."""

from __future__ import annotations

import subprocess
import sys

HEAVY = ("pymoo.algorithms", "matplotlib", "rich.progress", "scipy.interpolate", "ruckig")


def test_cli_plan_and_loader_import_light() -> None:
    code = ("import sys, dockctl.host.cli.plan, dockctl.host.planning.output; "
            f"print([m for m in {HEAVY!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout.strip()
    assert out == "[]"
