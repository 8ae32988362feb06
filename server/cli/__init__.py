"""The ``snakecpg`` command: train, bench, reproduce, sweep, experiment, replay, gait, serve.

The CLI lives in ``server`` because it is the outermost layer: it may import every package, and no
package imports it. :mod:`~snakecpg.server.cli.parser` builds the parser, :mod:`~snakecpg.server.cli.flags`
generates one flag per config field and parses every value, :mod:`~snakecpg.server.cli.commands` runs each
command.
"""

from __future__ import annotations

import argparse
import sys

from snakecpg.learning.config import ConfigError
from snakecpg.server.cli.commands import (  # noqa: F401 - the names this module had before it was a package
    _alias_run,
    _progress_bar,
    cmd_baseline,
    cmd_bench,
    cmd_experiment_list,
    cmd_experiment_report,
    cmd_experiment_run,
    cmd_gait,
    cmd_replay,
    cmd_reproduce,
    cmd_serve,
    cmd_sweep,
    cmd_train,
)
from snakecpg.server.cli.flags import (  # noqa: F401
    CONFIG_DEST,
    DEFAULT_RUNS_DIR,
    FLAG_ALIASES,
    add_config_flags,
    build_config,
    config_overrides,
    join_negative_values,
)
from snakecpg.server.cli.flags import drive_step as _drive_step  # noqa: F401
from snakecpg.server.cli.flags import finite_float as _finite_float  # noqa: F401
from snakecpg.server.cli.flags import float_list as _float_list  # noqa: F401
from snakecpg.server.cli.flags import optional_float as _optional_float  # noqa: F401
from snakecpg.server.cli.parser import add_engine_flags, make_parser  # noqa: F401


def main(argv: list[str] | None = None) -> int:
    """Run ``snakecpg`` with ``argv`` (default: the command line); the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = make_parser()
    if argv[:1] == ["baseline"]:  # its own parser takes every argument, --help included
        args = argparse.Namespace(func=cmd_baseline, args=argv[1:])
    else:
        args = parser.parse_args(join_negative_values(argv))
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"snakecpg: config error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; the run folder's logs are complete up to now", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
