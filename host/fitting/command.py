"""The external measurement command of ``dockctl align --measure CMD``."""

from __future__ import annotations

import shlex
import subprocess
from pathlib import Path

from dockctl.host.errors import InputError
from dockctl.host.fitting.errors import AlignmentFault
from dockctl.host.planning.pose import Pose

OUT_PLACEHOLDER = "{out}"
POSE_PLACEHOLDER = "{pose}"


def run_measure_command(command: str, out: str | Path, timeout_s: float = 120.0,
                        pose: Pose | None = None) -> Path:
    """Run an external measurement command that writes one measurement file.

    ``command`` is split like a shell would (``shlex.split``, no shell runs) and every
    ``{out}`` in it is replaced by ``out``; every ``{pose}`` by ``pose`` as ``x,y,z,yaw,pitch,roll``
    (for the virtual tracker, which needs to be told where the segment is).

    Args:
        command: e.g. ``"tracker-export --target {out}"``.
        out: the file the command must write; must not exist yet.
        timeout_s: the command is killed after this long.
        pose: the value of ``{pose}`` (mm, deg); required if the command contains it.

    Returns:
        ``out``, once the command exited 0 and left a non-empty file there.

    Raises:
        InputError: no ``{out}`` in the command, ``{pose}`` without a pose, unparseable
            quoting, ``out`` already exists, or the program is not found.
        AlignmentFault: the command failed, timed out or wrote nothing.
    """
    out = Path(out)
    try:
        argv = shlex.split(command)
    except ValueError as err:
        raise InputError(f"--measure: cannot split {command!r}: {err}") from None
    if not argv or not any(OUT_PLACEHOLDER in a for a in argv):
        raise InputError(f"--measure: the command must contain {OUT_PLACEHOLDER} "
                         f"(where it writes the measurement), got {command!r}")
    if out.exists():
        raise InputError(f"--measure: {out} already exists; refusing to mistake it for new data")
    if pose is None and any(POSE_PLACEHOLDER in a for a in argv):
        raise InputError(f"--measure: {POSE_PLACEHOLDER} in {command!r} but no pose to give it")
    pose_text = "" if pose is None else ",".join(f"{v:.6f}" for v in pose.as_array())
    argv = [a.replace(OUT_PLACEHOLDER, str(out)).replace(POSE_PLACEHOLDER, pose_text)
            for a in argv]
    try:
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s,
                              check=False, stdin=subprocess.DEVNULL)
    except FileNotFoundError:
        raise InputError(f"--measure: program not found: {argv[0]!r}") from None
    except subprocess.TimeoutExpired:
        raise AlignmentFault(f"measurement command timed out after {timeout_s:g} s: "
                             f"{shlex.join(argv)}") from None
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise AlignmentFault(f"measurement command exited {proc.returncode}: {last}")
    if not out.is_file() or out.stat().st_size == 0:
        raise AlignmentFault(f"measurement command exited 0 but wrote nothing to {out}")
    return out
