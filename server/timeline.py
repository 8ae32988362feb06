"""Time travel: any run's logged poses, and each browser's own place on a run's timeline.

* :class:`RunPoses`: one run folder's pose log (:mod:`learning.pose_log`) turned back into body
  poses with the run's own model (:class:`sim.model.PoseModel`), and the run's friction and target
  changes from events.jsonl. Works on a finished, interrupted or failed run and on the live one
  (the logs are re-read when they have grown).
* :class:`RunPosesCache`: a few of those, by run id, for one thread (each owns a MuJoCo MjData).
* :class:`ViewRegistry`: per-browser timeline states. A browser's viser view connects with a view
  key in its websocket path (``ws://host:port/view/<key>``, the page makes a random key per tab);
  ``PUT /api/views/<key>`` sets what that view shows (the live run, or run R at time t, paused or
  playing at x1 / x10) and the viewer draws it into that browser's scene only.
"""

from __future__ import annotations

import collections
import json
import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from learning.config import ConfigError, ExperimentConfig, from_dict
from learning.experiment import BodyPose
from learning.pose_log import PoseLog, PoseLogError
from learning.run_folder import even_indices, read_events
from sim.model import PoseModel

VIEW_KEY_RE = re.compile(r"^[0-9a-f]{16,64}$")
"""A view key: 16 to 64 lower-case hex digits (the page makes 32 from crypto.getRandomValues)."""
VIEW_PATH_PREFIX = "/view/"
MAX_VIEWS = 256
"""At most this many view states are kept (the least recently set ones go first)."""


class NoPoseLog(LookupError):
    """The run has no (readable) pose log: written before pose logs existed, or with pose_log off."""


@dataclass(frozen=True)
class Change:
    """A friction or target change during a run, at sim time ``t_s`` (it applies to the steps after)."""

    t_s: float
    kind: Literal["friction", "target"]
    value: float


@dataclass(frozen=True)
class PoseAt:
    """The snake at one time of a run."""

    run_id: str
    t_s: float
    """The time shown: a logged step's (nearest), or between two (interpolated)."""
    step: int | None
    """Index of the logged step (0 = the first, at t = one control interval); None if interpolated."""
    pose: BodyPose
    friction: float
    target_deg: float
    n_links: int

    @property
    def head_xy(self) -> tuple[float, float]:
        p = self.pose.positions[0]
        return float(p[0]), float(p[1])


class RunPoses:
    """One run folder's pose log as body poses (see the module docstring). Thread-safe."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = Path(run_dir)
        self.run_id = self.run_dir.name
        if not PoseLog.exists(self.run_dir):
            raise NoPoseLog(
                f"run {self.run_id} has no pose log (pose.bin): it was written before pose logs "
                "existed, or with pose_log off"
            )
        try:
            doc = json.loads((self.run_dir / "config.json").read_text())
            self.cfg: ExperimentConfig = from_dict(ExperimentConfig, doc.get("config", {}))
            self.log = PoseLog(self.run_dir)
        except (OSError, ValueError, ConfigError, PoseLogError) as exc:
            raise NoPoseLog(f"run {self.run_id}: its pose log cannot be read ({exc})") from None
        self.model_cfg = self.cfg.system.model
        self.n_segments = self.cfg.system.cpg.n_segments
        self._kin = PoseModel(self.model_cfg)
        if self._kin.nq != self.log.nq:
            raise NoPoseLog(f"run {self.run_id}: its pose log does not fit its model")
        self._lock = threading.Lock()
        self._events_size = -1
        self._changes: tuple[Change, ...] = ()

    # ------------------------------------------------------------ what the run did
    def changes(self) -> tuple[Change, ...]:
        """The friction and target changes (events.jsonl), re-read when it has grown."""
        path = self.run_dir / "events.jsonl"
        try:
            size = path.stat().st_size
        except OSError:
            return self._changes
        if size != self._events_size:
            out = []
            for ev in read_events(self.run_dir):
                kind = ev.get("event")
                try:
                    if kind == "friction_changed":
                        out.append(Change(float(ev["t_s"]), "friction", float(ev["friction"])))
                    elif kind == "target_changed":
                        out.append(Change(float(ev["t_s"]), "target", float(ev["target_heading_deg"])))
                except (KeyError, TypeError, ValueError):
                    continue
            self._changes = tuple(out)
            self._events_size = size
        return self._changes

    def conditions_at(self, t_s: float) -> tuple[float, float]:
        """(friction, target heading deg) during the step that ends at ``t_s``."""
        friction = self.cfg.friction_schedule[0][1]
        target = self.cfg.target_heading_deg
        for c in self.changes():
            if c.t_s >= t_s - 1e-9:
                break
            if c.kind == "friction":
                friction = c.value
            else:
                target = c.value
        return friction, target

    def time_range(self) -> tuple[float, float] | None:
        """(first, last) logged step time (s), or None while nothing is logged."""
        times = self.log.times()
        if len(times) == 0:
            return None
        return float(times[0]), float(times[-1])

    def steps(self) -> int:
        return len(self.log.times())

    # ------------------------------------------------------------ poses
    def pose_at(self, t_s: float, interpolate: bool = False) -> PoseAt | None:
        """The snake at ``t_s``: the nearest logged step, or (``interpolate``) between the two around
        it; None while nothing is logged. ``t_s`` outside the logged range is clamped."""
        with self._lock:
            step: int | None
            if interpolate:
                got = self.log.interpolated(t_s)
                if got is None:
                    return None
                t, qpos = got
                step = None
            else:
                near = self.log.nearest(t_s)
                if near is None:
                    return None
                step, t, qpos = near
            positions, wxyzs = self._kin.poses(qpos)
            mn = self.log.motoneurons_at(t)
        if mn is None:
            mn = np.zeros((self.n_segments, 2))
        friction, target = self.conditions_at(t)
        return PoseAt(
            run_id=self.run_id,
            t_s=t,
            step=step,
            pose=BodyPose(positions, wxyzs, mn),
            friction=friction,
            target_deg=target,
            n_links=self.model_cfg.n_links,
        )

    def head_path(self, max_points: int = 4000) -> np.ndarray:
        """The head's path (n, 3): x, y (m) and the friction of each point, at most ``max_points``
        points evenly spaced in time (the last one always in)."""
        with self._lock:
            times, xy = self.log.head_path()
        if len(times) == 0:
            return np.zeros((0, 3))
        idx = even_indices(len(times), max_points)
        friction = np.full(len(idx), self.cfg.friction_schedule[0][1])
        for c in self.changes():
            if c.kind == "friction":
                friction[times[idx] > c.t_s + 1e-9] = c.value
        return np.column_stack((xy[idx], friction))


class RunPosesCache:
    """The :class:`RunPoses` of the last few runs asked for, by folder. Thread-safe."""

    def __init__(self, size: int = 4) -> None:
        self.size = size
        self._items: collections.OrderedDict[Path, RunPoses] = collections.OrderedDict()
        self._lock = threading.Lock()

    def get(self, run_dir: Path) -> RunPoses:
        """Raises :class:`NoPoseLog` for a run without a readable pose log (also one whose pose log
        went away since it was first read)."""
        key = Path(run_dir)
        with self._lock:
            item = self._items.get(key)
            if item is not None:
                if PoseLog.exists(key):
                    self._items.move_to_end(key)
                    return item
                del self._items[key]
        item = RunPoses(key)
        with self._lock:
            self._items[key] = item
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        return item


# ---------------------------------------------------------------------- per-browser views
@dataclass(frozen=True)
class ViewState:
    """What one browser's 3D view shows. ``run_dir`` None: the live run (the shared scene)."""

    key: str
    run_id: str | None = None
    run_dir: Path | None = None
    t_anchor_s: float = 0.0
    """The time shown when the state was set (s)."""
    wall_anchor_s: float = field(default_factory=time.perf_counter)
    playing: bool = False
    rate: float = 1.0
    """Sim seconds per wall second while playing (x1 or x10)."""

    @property
    def live(self) -> bool:
        return self.run_dir is None

    def time_at(self, now: float, t_range: tuple[float, float] | None) -> float:
        """The time to show at wall time ``now`` (perf_counter), kept inside ``t_range``."""
        t = self.t_anchor_s + (self.rate * (now - self.wall_anchor_s) if self.playing else 0.0)
        if t_range is not None:
            t = min(max(t, t_range[0]), t_range[1])
        return t


class ViewRegistry:
    """Every browser's :class:`ViewState`, and which view keys have a viser client connected now.
    Thread-safe: the API sets states, the viewer (in the worker thread) reads them."""

    def __init__(self, max_views: int = MAX_VIEWS) -> None:
        self.max_views = max_views
        self._states: collections.OrderedDict[str, ViewState] = collections.OrderedDict()
        self._connected: collections.Counter[str] = collections.Counter()
        self._lock = threading.Lock()

    def set(self, state: ViewState) -> ViewState:
        with self._lock:
            self._states[state.key] = state
            self._states.move_to_end(state.key)
            while len(self._states) > self.max_views:
                self._states.popitem(last=False)
        return state

    def get(self, key: str) -> ViewState:
        """The view's state (live if it was never set)."""
        with self._lock:
            return self._states.get(key) or ViewState(key=key)

    def attach(self, key: str) -> None:
        with self._lock:
            self._connected[key] += 1

    def detach(self, key: str) -> None:
        with self._lock:
            self._connected[key] -= 1
            if self._connected[key] <= 0:
                del self._connected[key]

    def connected(self, key: str) -> bool:
        with self._lock:
            return self._connected.get(key, 0) > 0


def view_key_from_path(path: str | None) -> str | None:
    """The view key of a viser websocket request path ``/view/<key>`` (None for any other path)."""
    if not path:
        return None
    path = path.partition("?")[0]
    if not path.startswith(VIEW_PATH_PREFIX):
        return None
    key = path[len(VIEW_PATH_PREFIX) :].strip("/")
    return key if VIEW_KEY_RE.fullmatch(key) else None
