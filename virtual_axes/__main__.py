"""``python -m dockctl.virtual_axes``: see :mod:`dockctl.virtual_axes.cli`."""

import sys

from dockctl.virtual_axes.cli import main

sys.exit(main())
