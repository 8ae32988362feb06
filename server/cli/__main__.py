"""``python -m server.cli``: the ``snakecpg`` command (the served process and the tests start it so)."""

import sys

from server.cli import main

sys.exit(main())
