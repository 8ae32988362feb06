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

import numpy as np
import viser

from snakecpg.server.live.frames import make_frame
from snakecpg.server.store.poses import RunPoses
from snakecpg.server.viewer.meshes import capsule_mesh, quat_mul, wheel_mesh, wheel_mesh_tilts

GHOST_ROOT = "/ghost"
GHOST_RGB = (120, 170, 255)
GHOST_OPACITY = 0.45
GHOST_INFLATE = 1.3
"""The ghost's links and wheels are this much thicker than the snake's, so a ghost lying on the snake
(the same run, or two runs that agree) shows as a shell around it rather than hiding in its depth."""


class GhostSnake:
    """The ghost's nodes in one browser's scene (``client.scene``), moved by :meth:`show`."""

    def __init__(self, client: viser.ClientHandle, poses: RunPoses) -> None:
        self.run_dir: Path = poses.run_dir
        self.run_id = poses.run_id
        m = poses.model_cfg
        n = m.n_links
        scene = client.scene
        self.root = scene.add_frame(GHOST_ROOT, show_axes=False, visible=False)
        identity = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (n, 1))
        verts, faces = capsule_mesh(m.link_length_m, GHOST_INFLATE * m.link_radius_m)
        self.links = scene.add_batched_meshes_simple(
            f"{GHOST_ROOT}/links", verts, faces,
            batched_wxyzs=identity, batched_positions=np.zeros((n, 3)), batched_colors=GHOST_RGB,
            opacity=GHOST_OPACITY, cast_shadow=False, receive_shadow=False, lod="off",
        )  # fmt: skip
        verts, faces = wheel_mesh(
            GHOST_INFLATE * m.wheel_radius_m, GHOST_INFLATE * max(2 * m.wheel_width_m, 0.01)
        )
        self._wheel_tilts = wheel_mesh_tilts(m)
        self.wheels = scene.add_batched_meshes_simple(
            f"{GHOST_ROOT}/wheels", verts, faces,
            batched_wxyzs=np.tile(identity[:1], (2 * n, 1)), batched_positions=np.zeros((2 * n, 3)),
            batched_colors=GHOST_RGB, opacity=GHOST_OPACITY, flat_shading=True, cast_shadow=False,
            receive_shadow=False, lod="off",
        )  # fmt: skip
        self._n = n
        self._client = client
        self.shown_t: float | None = None
        """The ghost's time on show (s); None while hidden."""
        self.frames = 0

    def show(self, poses: RunPoses, t_s: float | None) -> None:
        """Put the ghost where its run was at ``t_s`` (None, or outside its pose log: hidden)."""
        t_range = poses.time_range()
        if t_s is None or t_range is None or not (t_range[0] - 1e-9 <= t_s <= t_range[1] + 1e-9):
            if self.shown_t is not None:
                self.root.visible = False
                self.shown_t = None
            return
        if self.shown_t == t_s:
            return
        at = poses.pose_at(t_s, interpolate=True)
        if at is None:
            return
        frame = make_frame(at.run_id, at.t_s, at.pose, poses.model_cfg, at.target_deg, at.friction)
        n = self._n
        with self._client.atomic():
            self.links.batched_positions = frame.positions[:n]
            self.links.batched_wxyzs = frame.wxyzs[:n]
            self.wheels.batched_positions = frame.positions[n:]
            self.wheels.batched_wxyzs = quat_mul(frame.wxyzs[n:], self._wheel_tilts)
            self.root.visible = True
        self.shown_t = t_s
        self.frames += 1

    def remove(self) -> None:
        for node in (self.wheels, self.links, self.root):
            node.remove()
