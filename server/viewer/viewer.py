"""The 3D view: a viser server showing the live run, as the worker's
:class:`~snakecpg.server.live.publisher.Publisher`.

It wires :class:`~snakecpg.server.viewer.scene.SnakeScene` (the shared scene),
:class:`~snakecpg.server.viewer.floor.FloorPatches` (the live floor's patches) and
:class:`~snakecpg.server.viewer.panel.ViewPanel` (per-browser view options) to one viser server, and draws
each scrubbing browser's own view of a run's timeline (:mod:`snakecpg.server.viewer.views`), that run's floor
as it was at the time on show included, into that browser's scene. On a server without a token,
:meth:`ViserViewer.place_by_click` lets a browser place patches by clicking the floor
(:mod:`snakecpg.server.viewer.placing`), and a second run's snake as a ghost in the browsers that ask
for one (:mod:`snakecpg.server.viewer.ghost`). Every method but that one runs in the worker thread.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import viser

from snakecpg.learning.config.run import RunConfig
from snakecpg.learning.record.pose_log import PoseLogError
from snakecpg.learning.run.floor import floor_at
from snakecpg.server.live.commands import ChangeFloor
from snakecpg.server.live.frames import Frame, make_frame
from snakecpg.server.live.history import TrailBuffer
from snakecpg.server.live.status import Status
from snakecpg.server.store.poses import NoPoseLog, RunPoses, RunPosesCache
from snakecpg.server.viewer.floor import LIVE_ROOT, FloorPatches
from snakecpg.server.viewer.ghost import GhostSnake
from snakecpg.server.viewer.panel import ClientView, ViewPanel
from snakecpg.server.viewer.placing import ClickPlacer
from snakecpg.server.viewer.scene import SnakeScene
from snakecpg.server.viewer.views import ViewRegistry

log = logging.getLogger("snakecpg.server")

SCRUB_TRAIL_ROOT = "/scrub_trail"
SCRUB_FLOOR_ROOT = "/scrub_floor"
TRAIL_REFRESH_S = 1.0
"""How often a scrubbed run that is still being written gets the new part of its trail."""


@dataclass
class _Scrub:
    """One browser's own scene while it shows a run's timeline instead of the live run."""

    run_dir: Path
    scene: SnakeScene
    hide_live_trail: object
    floor: FloorPatches
    hide_live_floor: object
    trail: TrailBuffer = field(default_factory=TrailBuffer)
    trail_points: int = 0
    trail_at: float = -1e9
    shown_t: float | None = None
    frames: int = 0

    def remove(self) -> None:
        self.scene.remove()
        self.hide_live_trail.remove()
        self.floor.remove()
        self.hide_live_floor.remove()


class ViserViewer:
    """Shows the worker's frames and trail on ``server``; counts the browsers watching; draws the
    timeline views that ``views`` (set through ``PUT /api/views/<key>``) asks for."""

    def __init__(
        self, server: viser.ViserServer, base_config: RunConfig, views: ViewRegistry | None = None
    ) -> None:
        self.server = server
        self.scene = SnakeScene(server, base_config.system.model, base_config.system.cpg.n_segments)
        self.views = views if views is not None else ViewRegistry()
        self.panel = ViewPanel(server, self.views)
        self.floor_patches = FloorPatches(server, LIVE_ROOT)
        """The live run's floor, in the shared scene."""
        self.placer: ClickPlacer | None = None
        """Placing patches by clicking the floor; None (the default, and always with a token): off."""
        self._scrubs: dict[int, _Scrub] = {}
        self._ghosts: dict[int, GhostSnake] = {}
        self._live_t: float | None = None
        """The live run's latest frame's sim time (s)."""
        self._poses = RunPosesCache()
        self.scrub_frames = 0
        """Frames drawn into scrubbing browsers' own scenes so far (all browsers)."""

    @property
    def n_clients(self) -> int:
        return self.panel.n_clients

    def run_started(self, status: Status) -> None:
        self.scene.clear_trail()
        self._live_t = None

    def frame(self, frame: Frame) -> None:
        self.scene.frame(frame)
        self._live_t = frame.sim_time_s
        self.panel.follow(np.array([*frame.centroid_xy, 0.0]), skip=set(self._scrubs))

    def trail(self, trail: TrailBuffer) -> None:
        self.scene.trail(trail)

    def floor(self, patches: list[dict]) -> None:
        """The live run's floor changed: draw its patches anew in the shared scene."""
        self.floor_patches.show(patches)

    def place_by_click(self, submit: Callable[[ChangeFloor], Future]) -> None:
        """Let browsers that ask for it (``PUT /api/views/<key>/placing``) place patches by clicking the
        floor, sent through ``submit`` (the worker's). Only for a server without a token: viser has no
        login (:mod:`snakecpg.server.viewer.placing`). Called once, before the worker starts."""
        self.placer = ClickPlacer(self.views, submit)

    # ------------------------------------------------------------------ timeline views
    def tick(self, now: float) -> None:
        """Draw every scrubbing browser's view at wall time ``now`` (about 30 times a second)."""
        views = {v.client.client_id: v for v in self.panel.views()}
        for client_id in [c for c in self._scrubs if c not in views]:
            self._scrubs.pop(client_id)  # the browser left; its scene went with it
        for client_id in [c for c in self._ghosts if c not in views]:
            self._ghosts.pop(client_id)
        placer = self.placer
        for client_id, view in views.items():
            if view.key is None:
                continue
            try:
                self._tick_one(client_id, view, now)
            except PoseLogError:
                pass  # a pose log deleted under the server: nothing to draw
            except Exception:  # a browser that just left, or a bug: never stop the others or training
                log.exception("timeline view of client %s", client_id)
            try:
                self._tick_ghost(client_id, view)
            except PoseLogError:
                pass
            except Exception:  # a browser that just left, or a bug
                log.exception("ghost of client %s", client_id)
            if placer is not None:
                try:
                    placer.sync(view, live=client_id not in self._scrubs)
                except Exception:  # a browser that just left
                    log.debug("click placing of client %s", client_id, exc_info=True)
        if placer is not None:
            placer.forget_all_but(set(views))

    def _tick_one(self, client_id: int, view: ClientView, now: float) -> None:
        """One browser's view: end, start or move its own scene as its view state says."""
        assert view.key is not None
        state = self.views.get(view.key)
        scrub = self._scrubs.get(client_id)
        if state.live or state.run_dir is None:
            if scrub is not None:
                self._end_scrub(client_id)
            return
        try:
            poses = self._poses.get(state.run_dir)
        except NoPoseLog:
            return
        t = state.time_at(now, poses.time_range())
        if scrub is None or scrub.run_dir != state.run_dir:
            if scrub is not None:
                self._end_scrub(client_id)
            scrub = self._start_scrub(view.client, client_id, poses)
        if now - scrub.trail_at >= TRAIL_REFRESH_S:
            self._grow_trail(scrub, poses, now)
        if scrub.shown_t == t:
            return
        at = poses.pose_at(t, interpolate=state.playing)
        if at is None:
            return
        frame = make_frame(at.run_id, at.t_s, at.pose, poses.model_cfg, at.target_deg, at.friction)
        scrub.scene.frame(frame)
        scrub.floor.show(floor_at(poses.floor_history(), t))  # redraws only when the set changes
        scrub.shown_t = t
        scrub.frames += 1
        self.scrub_frames += 1
        self.panel.follow_one(view, np.array([*frame.centroid_xy, 0.0]))

    def _tick_ghost(self, client_id: int, view: ClientView) -> None:
        """Draw (or take away) the ghost view ``view`` asks for, at the time the view shows."""
        assert view.key is not None
        wanted = self.views.ghost(view.key)
        ghost = self._ghosts.get(client_id)
        if ghost is not None and (wanted is None or wanted.run_dir != ghost.run_dir):
            self._ghosts.pop(client_id).remove()
            ghost = None
        if wanted is None:
            return
        try:
            poses = self._poses.get(wanted.run_dir)
        except NoPoseLog:
            return
        if ghost is None:
            ghost = self._ghosts[client_id] = GhostSnake(view.client, poses)
        scrub = self._scrubs.get(client_id)
        t = scrub.shown_t if scrub is not None else self._live_t
        if ghost.show(poses, t):
            self.views.ghost_drawn(view.key, wanted.run_id, ghost.shown_t)

    def _start_scrub(self, client: viser.ClientHandle, client_id: int, poses: RunPoses) -> _Scrub:
        scene = SnakeScene(
            client, poses.model_cfg, poses.n_segments, shared=False, trail_root=SCRUB_TRAIL_ROOT
        )
        # The live run's trail, hidden for this browser: a client-scoped node of the same name shadows
        # the shared one, and its (shared) chunks hang under it.
        hide = client.scene.add_frame("/trail", show_axes=False, visible=False)
        # The live floor likewise; this run's floor goes under a root of its own.
        hide_floor = client.scene.add_frame(LIVE_ROOT, show_axes=False, visible=False)
        scrub = _Scrub(
            run_dir=poses.run_dir,
            scene=scene,
            hide_live_trail=hide,
            floor=FloorPatches(client, SCRUB_FLOOR_ROOT),
            hide_live_floor=hide_floor,
        )
        self._scrubs[client_id] = scrub
        return scrub

    def _end_scrub(self, client_id: int) -> None:
        scrub = self._scrubs.pop(client_id, None)
        if scrub is None:
            return
        try:
            scrub.remove()
        except Exception:  # a browser that just left
            log.debug("could not remove a timeline view", exc_info=True)

    def _grow_trail(self, scrub: _Scrub, poses: RunPoses, now: float) -> None:
        scrub.trail_at = now
        path = poses.head_path(max_points=1 << 30)
        if len(path) == scrub.trail_points:
            return
        for x, y, mu in path[scrub.trail_points :]:
            scrub.trail.append(float(x), float(y), float(mu))
        scrub.trail_points = len(path)
        scrub.scene.trail(scrub.trail)
