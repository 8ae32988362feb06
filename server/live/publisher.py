"""Where the training worker sends what the 3D view shows: the :class:`Publisher` protocol.

The worker calls every method from its own thread, at fixed wall-clock rates (never per step). The
viser view (:class:`snakecpg.server.viewer.viewer.ViserViewer`) implements it; :class:`NullPublisher` shows
nothing (tests, and a server whose view failed).
"""

from __future__ import annotations

from typing import Protocol

from snakecpg.server.live.frames import Frame
from snakecpg.server.live.history import TrailBuffer
from snakecpg.server.live.status import Status


class Publisher(Protocol):
    """What the worker publishes to viewers."""

    def run_started(self, status: Status) -> None:
        """A new run began (clear what belonged to the previous one)."""

    def frame(self, frame: Frame) -> None:
        """The snake's pose now (about 30 times a second)."""

    def trail(self, trail: TrailBuffer) -> None:
        """The head's path so far (a few times a second, when it grew)."""

    def floor(self, patches: list[dict]) -> None:
        """The live run's floor patches changed (each a table with its ``id``, in the order added;
        [] for a uniform floor)."""

    def tick(self, now: float) -> None:
        """Every frame period (about 30 times a second), run or no run: the browsers that scrub a
        timeline of their own are drawn here (``now``: perf_counter)."""


class NullPublisher:
    """A publisher that shows nothing."""

    def run_started(self, status: Status) -> None:
        pass

    def frame(self, frame: Frame) -> None:
        pass

    def trail(self, trail: TrailBuffer) -> None:
        pass

    def floor(self, patches: list[dict]) -> None:
        pass

    def tick(self, now: float) -> None:
        pass
