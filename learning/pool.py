"""Running independent jobs (training runs, gait measurements) in worker processes.

One helper for every experiment command: ``jobs <= 1`` runs in this process (easy to debug and to
profile), more starts a ``spawn`` pool (fresh interpreters: MuJoCo and numba state are never forked).
Results come back in the order of the tasks.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from typing import Any


def map_jobs(fn: Callable[[Any], Any], tasks: Sequence[Any], jobs: int) -> list[Any]:
    """``[fn(t) for t in tasks]``, in ``jobs`` processes. ``fn`` must be a module-level function."""
    if jobs <= 1:
        return [fn(t) for t in tasks]
    with mp.get_context("spawn").Pool(jobs) as pool:
        return list(pool.imap(fn, tasks))
