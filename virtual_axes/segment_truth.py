"""What the embedded virtual drives publish for the virtual tracker: their true joint
positions (the physics, not the encoders), in a file of their own.

The embedded backend runs inside the host's process; a measurement command is a child of that
process. On start the backend writes the file (every ``PERIOD_S``, atomically) and names it in
the environment variable ``DOCKCTL_VIRTUAL_JOINTS_FILE``, which every child inherits; the
virtual tracker (``python -m dockctl.virtual_axes.tracker --out FILE`` with no ``--true-pose``)
reads it and measures the segment where it truly is. The host only runs the command it was
given, as on a real cell with a real tracker.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
import threading
from collections.abc import Callable, Mapping
from pathlib import Path

from dockctl.virtual_axes.errors import ConfigError

ENV_VAR = "DOCKCTL_VIRTUAL_JOINTS_FILE"
PERIOD_S = 0.1
JOINTS = ("J1", "J2", "J3", "J4", "J5", "J6", "J7", "J8")

logger = logging.getLogger(__name__)


class TruthPublisher:
    """Writes ``truth()`` (joint name -> mm/deg) to a private file every ``period_s``.

    Args:
        truth: the drives' true positions by joint name.
        period_s: how often the file is rewritten.
    """

    def __init__(self, truth: Callable[[], Mapping[str, float]], period_s: float = PERIOD_S
                 ) -> None:
        self.truth, self.period_s = truth, period_s
        self._dir: Path | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def path(self) -> Path | None:
        return None if self._dir is None else self._dir / "joints.json"

    def start(self) -> None:
        self._dir = Path(tempfile.mkdtemp(prefix="dockctl-virtual-segment-"))
        self.write()
        os.environ[ENV_VAR] = str(self.path)
        self._thread = threading.Thread(target=self._run, name="virtual-segment-truth",
                                        daemon=True)
        self._thread.start()

    def write(self) -> None:
        """The true joints now, replacing the file atomically (a reader never sees half)."""
        positions = self.truth()
        text = json.dumps({"joints": [float(positions[name]) for name in JOINTS]})
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, self.path)

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            try:
                self.write()
            except Exception as err:  # the drives stopped under us: the file stays as it was
                logger.debug("virtual segment truth not written: %s", err)
                return

    def stop(self) -> None:
        """Stop writing, remove the file, and the variable if it still names it. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None
        if self._dir is not None:
            if os.environ.get(ENV_VAR) == str(self.path):
                del os.environ[ENV_VAR]
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None


def read_true_joints(environ: Mapping[str, str] | None = None) -> tuple[float, ...]:
    """J1..J8 as the running embedded drives last published them (mm, J4/J8 deg).

    Raises:
        ConfigError: no embedded virtual drives publish (the variable unset), or the file is
            unreadable.
    """
    environ = os.environ if environ is None else environ
    name = environ.get(ENV_VAR)
    if not name:
        raise ConfigError(f"no --true-pose given and no embedded virtual axes publish the "
                          f"segment ({ENV_VAR} is not set)")
    try:
        joints = json.loads(Path(name).read_text(encoding="utf-8"))["joints"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigError(f"{ENV_VAR}={name}: cannot read the virtual segment: {err}") from None
    if not isinstance(joints, list) or len(joints) != 8:
        raise ConfigError(f"{ENV_VAR}={name}: expected eight joint positions")
    return tuple(float(v) for v in joints)
