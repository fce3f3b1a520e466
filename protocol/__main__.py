"""``python -m dockctl.protocol``: regenerate ``protocol/kyct_drive.eds`` from ``protocol/od_table.py``."""

from dockctl.protocol.eds import main

raise SystemExit(main())
