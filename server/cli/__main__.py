"""``python -m snakecpg.server.cli``: the ``snakecpg`` command (the served process and the tests start it
so)."""

import sys

from snakecpg.server.cli import main

sys.exit(main())
