"""Each browser's own place on a run's timeline: view states, by view key.

A browser's viser view connects with a view key in its websocket path (``ws://host:port/view/<key>``;
the page makes a random key per tab). ``PUT /api/views/<key>`` sets what that view shows (the live
run, or run R at time t, paused or playing at x1 / x10), :class:`ViewRegistry` keeps it, and the
viewer (:mod:`snakecpg.server.viewer.viewer`) draws it into that browser's scene only.

``PUT /api/views/<key>/placing`` sets the patch a click on the floor of that view places (its shape,
size and friction; :mod:`snakecpg.server.viewer.placing`), and ``PUT /api/views/<key>/ghost`` the run
drawn translucent beside what the view shows (:mod:`snakecpg.server.viewer.ghost`), kept here too.
"""

from __future__ import annotations

import collections
import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

VIEW_KEY_RE = re.compile(r"^[0-9a-f]{16,64}$")
"""A view key: 16 to 64 lower-case hex digits (the page makes 32 from crypto.getRandomValues)."""
VIEW_PATH_PREFIX = "/view/"
MAX_VIEWS = 256
"""At most this many view states are kept (the least recently set ones go first)."""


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
        self._placing: collections.OrderedDict[str, dict] = collections.OrderedDict()
        self._ghosts: collections.OrderedDict[str, Ghost] = collections.OrderedDict()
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

    def set_placing(self, key: str, template: dict | None) -> None:
        """What a click on the floor of view ``key`` places: a patch's fields but its centre (shape,
        sizes in m, angle in deg, friction), or None: clicks place nothing."""
        with self._lock:
            if template is None:
                self._placing.pop(key, None)
                return
            self._placing[key] = dict(template)
            self._placing.move_to_end(key)
            while len(self._placing) > self.max_views:
                self._placing.popitem(last=False)

    def placing(self, key: str) -> dict | None:
        """The patch template clicks in view ``key`` place (a copy), or None."""
        with self._lock:
            template = self._placing.get(key)
            return dict(template) if template is not None else None

    def set_ghost(self, key: str, ghost: Ghost | None) -> None:
        """The run drawn as a ghost in view ``key`` (None: no ghost)."""
        with self._lock:
            if ghost is None:
                self._ghosts.pop(key, None)
                return
            self._ghosts[key] = ghost
            self._ghosts.move_to_end(key)
            while len(self._ghosts) > self.max_views:
                self._ghosts.popitem(last=False)

    def ghost(self, key: str) -> Ghost | None:
        with self._lock:
            return self._ghosts.get(key)

    def ghost_drawn(self, key: str, run_id: str, t_s: float | None) -> None:
        """The viewer drew view ``key``'s ghost of ``run_id`` at ``t_s`` (None: hidden)."""
        with self._lock:
            ghost = self._ghosts.get(key)
            if ghost is not None and ghost.run_id == run_id:
                ghost.drawn_t_s = t_s
                ghost.frames += t_s is not None


@dataclass
class Ghost:
    """A view's ghost: the run, and what the viewer last drew of it."""

    run_id: str
    run_dir: Path
    drawn_t_s: float | None = None
    """The sim time the ghost was last drawn at in the view (s); None: not drawn (yet, or hidden
    because its pose log does not reach the time on show)."""
    frames: int = 0
    """How many times the viewer has drawn it."""


def view_key_from_path(path: str | None) -> str | None:
    """The view key of a viser websocket request path ``/view/<key>`` (None for any other path)."""
    if not path:
        return None
    path = path.partition("?")[0]
    if not path.startswith(VIEW_PATH_PREFIX):
        return None
    key = path[len(VIEW_PATH_PREFIX) :].strip("/")
    return key if VIEW_KEY_RE.fullmatch(key) else None
