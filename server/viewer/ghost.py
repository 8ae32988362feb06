"""A second run's snake, drawn translucent in one browser's 3D view on the same time axis: the ghost.

``PUT /api/views/<key>/ghost`` names the run (:class:`snakecpg.server.viewer.views.ViewRegistry`
keeps it per view key); the viewer then draws, in that browser's own scene only, the ghost run's links
and wheels as they were at the sim time the view shows (the live run's latest time, or the time on
the timeline), interpolated between its logged steps, pale blue and see-through
(:data:`GHOST_RGB`, :data:`GHOST_OPACITY`, the same as a film's ghost), hidden where the ghost's pose
log does not reach that time. Its methods run in the worker thread.
"""

from __future__ import annotations

from pathlib import Path

import viser

from snakecpg.server.live.frames import make_frame
from snakecpg.server.store.poses import RunPoses
from snakecpg.server.viewer.scene import BodyMeshes
from snakecpg.sim.render import GHOST_RGBA

GHOST_ROOT = "/ghost"
GHOST_RGB = tuple(round(255 * c) for c in GHOST_RGBA[:3])
GHOST_OPACITY = GHOST_RGBA[3]
"""A film's ghost colour and opacity (:data:`snakecpg.sim.render.GHOST_RGBA`)."""
GHOST_THICKNESS = 1.3
"""The ghost's links and wheels are this much thicker than the snake's, so a ghost lying on the snake
(the same run, or two runs that agree) shows as a shell around it rather than hiding in its depth."""


class GhostSnake:
    """The ghost's nodes in one browser's scene (``client.scene``), moved by :meth:`show`."""

    def __init__(self, client: viser.ClientHandle, poses: RunPoses) -> None:
        self.run_dir: Path = poses.run_dir
        self.run_id = poses.run_id
        self.root = client.scene.add_frame(GHOST_ROOT, show_axes=False, visible=False)
        self.body = BodyMeshes(
            client.scene, GHOST_ROOT, poses.model_cfg, GHOST_RGB, GHOST_RGB, GHOST_OPACITY, GHOST_THICKNESS
        )
        self._client = client
        self.shown_t: float | None = None
        """The ghost's time on show (s); None while hidden."""

    def show(self, poses: RunPoses, t_s: float | None) -> bool:
        """Put the ghost where its run was at ``t_s`` (None, or outside its pose log: hidden).
        Whether that changed what is drawn."""
        if t_s is not None and t_s == self.shown_t:
            return False
        t_range = poses.time_range()
        if t_s is None or t_range is None or not (t_range[0] - 1e-9 <= t_s <= t_range[1] + 1e-9):
            if self.shown_t is None:
                return False
            self.root.visible = False
            self.shown_t = None
            return True
        at = poses.pose_at(t_s, interpolate=True)
        if at is None:
            return False
        frame = make_frame(at.run_id, at.t_s, at.pose, poses.model_cfg, at.target_deg, at.friction)
        with self._client.atomic():
            self.body.place(frame.positions, frame.wxyzs)
            self.root.visible = True
        self.shown_t = t_s
        return True

    def remove(self) -> None:
        self.body.remove()
        self.root.remove()
