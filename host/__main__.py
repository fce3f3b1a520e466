import sys

from dockctl.host.cli import main

sys.exit(main())
