"""Pacing the live run against the wall clock, and measuring how fast it goes.

A :class:`Pacer` says when the next control step is due so that sim time tracks wall time x
``speed`` (``None``: as fast as possible). A :class:`RateMeter` measures sim seconds per wall second
over the last few seconds (the status's real-time factor).
"""

from __future__ import annotations

import collections
import math
import threading

MAX_LAG_S = 0.25
"""A paced run that falls further behind its schedule than this is re-anchored (no catch-up burst)."""
RTF_WINDOW_S = 2.0
"""The real-time factor is measured over this much recent wall time."""


def speed_label(factor: float | None) -> str:
    """``"max"`` or e.g. ``"x10"``."""
    if factor is None:
        return "max"
    return f"x{factor:g}"


class Pacer:
    """When the next step is due: sim time runs at ``speed`` x wall time from an anchor."""

    def __init__(self, speed: float | None = 1.0) -> None:
        self.speed = speed
        """Sim seconds per wall second, or None for as fast as possible."""
        self._anchor = (0.0, 0.0)  # (wall s, sim s) the pacing counts from

    @property
    def label(self) -> str:
        return speed_label(self.speed)

    def reanchor(self, now: float, sim_time_s: float) -> None:
        """Count the pacing from (``now``, ``sim_time_s``): after a pause, a speed change, a new run."""
        self._anchor = (now, sim_time_s)

    def set_speed(self, speed: float | None, now: float, sim_time_s: float) -> None:
        self.speed = speed
        self.reanchor(now, sim_time_s)

    def wait_s(self, now: float, sim_time_s: float) -> float:
        """Seconds until a step at ``sim_time_s`` is due (0 if due now). A run that has fallen more
        than :data:`MAX_LAG_S` behind is re-anchored, so it goes on at its pace instead of racing."""
        if self.speed is None:
            return 0.0
        anchor_wall, anchor_sim = self._anchor
        due = anchor_wall + (sim_time_s - anchor_sim) / self.speed
        if now - due > MAX_LAG_S:
            self.reanchor(now, sim_time_s)
            return 0.0
        return due - now

    def wall_per_step_s(self, dt_s: float) -> float:
        """Wall seconds between two steps of ``dt_s`` sim seconds (0 at max speed)."""
        return 0.0 if self.speed is None else dt_s / self.speed


class RateMeter:
    """Sim seconds per wall second over the last :data:`RTF_WINDOW_S`. Any thread may read it."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._samples: collections.deque[tuple[float, float]] = collections.deque()

    def clear(self) -> None:
        with self._lock:
            self._samples.clear()

    def add(self, now: float, sim_time_s: float) -> None:
        """A control step ended at wall time ``now`` and sim time ``sim_time_s``."""
        with self._lock:
            samples = self._samples
            samples.append((now, sim_time_s))
            while len(samples) > 2 and now - samples[0][0] > RTF_WINDOW_S:
                samples.popleft()

    def rate(self, now: float) -> float:
        """The rate at wall time ``now``; 0 when nothing moved in the last half second."""
        with self._lock:
            samples = list(self._samples)
        return window_rate(samples, now)


def window_rate(samples: list[tuple[float, float]], now: float) -> float:
    """Sim seconds per wall second over the recent samples (wall s, sim s); 0 when nothing moves."""
    recent = [s for s in samples if now - s[0] <= RTF_WINDOW_S]
    if len(recent) < 2 or now - recent[-1][0] > 0.5:
        return 0.0
    wall = recent[-1][0] - recent[0][0]
    rate = (recent[-1][1] - recent[0][1]) / wall if wall > 0 else 0.0
    return rate if math.isfinite(rate) else 0.0
