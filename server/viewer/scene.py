"""The 3D scene on a viser server: the floor, the snake's links and wheels, its motoneuron bars, the
target arrow and the head's trail, and their updates from the worker's frames.

The live scene is shared by every browser (``server.viewer.scene``, replayed to late joiners). A browser
that scrubs a run's timeline gets a second :class:`SnakeScene` built on its own ``client.scene``
(same names, so its nodes shadow the shared ones for that browser only; :mod:`snakecpg.server.viewer.views`).
Its methods run in the worker thread.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import viser

from snakecpg.server.live.frames import Frame
from snakecpg.server.live.history import TrailBuffer
from snakecpg.server.viewer.meshes import (
    HEAD_RGB,
    LINK_RGB,
    TARGET_RGB,
    WHEEL_RGB,
    bar_mesh,
    capsule_mesh,
    mn_bar_layout,
    mn_bar_state,
    quat_mul,
    wheel_mesh,
    wheel_mesh_tilts,
    yaw_wxyz,
)
from snakecpg.sim.model import SnakeModelConfig
from snakecpg.sim.render import friction_rgb

GRID_SIZE_M = 8.0
"""Side of the floor grid square, which moves with the snake in whole sections."""
GRID_SECTION_M = 1.0
TARGET_ARROW_M = 0.6
TRAIL_THICKNESS_M = 0.012


class BodyMeshes:
    """One snake's links and wheels: two batched meshes under ``root`` in ``scene`` (a server's or a
    client's), in ``link_colors`` and ``wheel_colors``; ``opacity`` (None: opaque) and ``thickness``
    (a factor on the links' and wheels' radii and the wheels' width) let a ghost use them too."""

    def __init__(
        self,
        scene: Any,
        root: str,
        model: SnakeModelConfig,
        link_colors: Any,
        wheel_colors: Any,
        opacity: float | None = None,
        thickness: float = 1.0,
    ) -> None:
        n = self.n_links = model.n_links
        identity = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (n, 1))
        verts, faces = capsule_mesh(model.link_length_m, thickness * model.link_radius_m)
        self.links = scene.add_batched_meshes_simple(
            f"{root}/links",
            verts,
            faces,
            batched_wxyzs=identity,
            batched_positions=np.zeros((n, 3)),
            batched_colors=link_colors,
            opacity=opacity,
            cast_shadow=False,
            receive_shadow=False,
            lod="off",
        )
        verts, faces = wheel_mesh(
            thickness * model.wheel_radius_m, thickness * max(2 * model.wheel_width_m, 0.01)
        )
        self.tilts = wheel_mesh_tilts(model)
        self.wheels = scene.add_batched_meshes_simple(
            f"{root}/wheels",
            verts,
            faces,
            batched_wxyzs=np.tile(identity[:1], (2 * n, 1)),
            batched_positions=np.zeros((2 * n, 3)),
            batched_colors=wheel_colors,
            opacity=opacity,
            flat_shading=True,
            cast_shadow=False,
            receive_shadow=False,
            lod="off",
        )

    def place(self, positions: np.ndarray, wxyzs: np.ndarray) -> None:
        """Bodies at ``positions`` (30, 3) and ``wxyzs`` (30, 4): the links, then the wheels (a
        :class:`Frame`'s, relative to ``root``'s frame)."""
        n = self.n_links
        self.links.batched_positions = positions[:n]
        self.links.batched_wxyzs = wxyzs[:n]
        self.wheels.batched_positions = positions[n:]
        self.wheels.batched_wxyzs = quat_mul(wxyzs[n:], self.tilts)

    def remove(self) -> None:
        self.wheels.remove()
        self.links.remove()


class SnakeScene:
    """Builds the scene nodes on ``server.viewer.scene`` and moves them to each :class:`Frame`.

    ``server`` may also be a :class:`viser.ClientHandle` with ``shared=False``: the nodes then go to
    that browser's own scene (no lights, which stay the shared scene's), and :meth:`remove` takes
    them away again, showing the shared scene's nodes once more.
    """

    def __init__(
        self,
        server: viser.ViserServer | viser.ClientHandle,
        model: SnakeModelConfig,
        n_segments: int,
        shared: bool = True,
        trail_root: str = "/trail",
    ) -> None:
        self.server = server
        self.model = model
        self.n_segments = n_segments
        self.trail_root = trail_root
        self._trail_nodes: dict[int, Any] = {}
        self._trail_sent: dict[int, int] = {}
        self._frame_count = 0
        if shared:
            self._build_world()
        self._build()

    def _build_world(self) -> None:
        scene = self.server.scene
        scene.set_up_direction("+z")
        # Plain lights, no environment map and no shadow maps: with an environment map the browser
        # keeps re-rendering even an idle scene (measured: most of a CPU core where WebGL runs in
        # software), and that CPU is taken from the training loop on the same machine.
        scene.configure_environment_map(None)
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.add_light_hemisphere(
            "/lights/sky", sky_color=(255, 255, 255), ground_color=(180, 170, 160), intensity=1.2
        )

    def _build(self) -> None:
        m = self.model
        scene = self.server.scene
        self.grid = scene.add_grid(
            "/floor",
            width=GRID_SIZE_M,
            height=GRID_SIZE_M,
            cell_size=0.1,
            section_size=GRID_SECTION_M,
            cell_color=(215, 215, 215),
            section_color=(150, 150, 150),
            plane_color=(250, 250, 247),
            plane_opacity=1.0,
            shadow_opacity=0.0,
            position=(0.0, 0.0, -0.001),
        )
        # The snake's meshes hang under a frame that moves with the centroid: the big motion is then a
        # plain transform update, which the browser applies at once (like the arrow and the camera),
        # and only the body's shape travels as instance arrays (applied a little later under load).
        self.snake_root = scene.add_frame("/snake", show_axes=False)
        n = m.n_links
        identity = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (n, 1))
        colors = np.tile(np.array(LINK_RGB, dtype=np.uint8), (n, 1))
        colors[0] = HEAD_RGB
        self.body = BodyMeshes(scene, "/snake", m, colors, WHEEL_RGB)
        self._bar_links, self._bar_offsets = mn_bar_layout(self.n_segments, m)
        nb = 2 * self.n_segments
        self._bar_width_m = 0.8 * n * m.link_length_m / self.n_segments
        verts, faces = bar_mesh()
        self.bars = scene.add_batched_meshes_simple(
            "/snake/mn_bars",
            verts,
            faces,
            batched_wxyzs=np.tile(identity[:1], (nb, 1)),
            batched_positions=np.zeros((nb, 3)),
            batched_scales=np.tile(np.array([self._bar_width_m, 0.012, 0.001]), (nb, 1)),
            batched_colors=np.zeros((nb, 3), dtype=np.uint8),
            cast_shadow=False,
            receive_shadow=False,
            lod="off",
        )
        self.target = scene.add_arrows(
            "/target",
            points=np.array([[[0.0, 0.0, 0.0], [TARGET_ARROW_M, 0.0, 0.0]]]),
            colors=TARGET_RGB,
            shaft_radius=0.008,
            head_radius=0.025,
            head_length=0.08,
            position=(0.0, 0.0, 0.004),
            wxyz=yaw_wxyz(0.0),
        )

    # ------------------------------------------------------------------ updates
    def frame(self, frame: Frame) -> None:
        """Move every node to ``frame`` (in one atomic update)."""
        n = self.model.n_links
        pos = frame.positions
        wxyz = frame.wxyzs
        cx, cy = frame.centroid_xy
        grid_xy = (round(cx / GRID_SECTION_M) * GRID_SECTION_M, round(cy / GRID_SECTION_M) * GRID_SECTION_M)
        self._frame_count += 1
        origin = np.array([cx, cy, 0.0])
        local = pos - origin
        bars = None
        if self._frame_count % 2 == 0:  # the bars at half the pose rate: they are 200 instances
            bars = mn_bar_state(
                local[:n], wxyz[:n], frame.motoneurons, self._bar_links, self._bar_offsets, self._bar_width_m
            )
        with self.server.atomic():
            self.snake_root.position = origin
            self.body.place(local, wxyz)
            if bars is not None:
                self.bars.batched_positions, self.bars.batched_wxyzs = bars[0], bars[1]
                self.bars.batched_scales, self.bars.batched_colors = bars[2], bars[3]
            self.target.position = (cx, cy, 0.004)
            self.target.wxyz = yaw_wxyz(frame.target_rad)
            self.grid.position = (grid_xy[0], grid_xy[1], -0.001)

    def remove(self) -> None:
        """Remove every node this scene added (a browser's own scene, when it goes back to live)."""
        self.clear_trail()
        self.body.remove()
        for node in (self.bars, self.snake_root, self.target, self.grid):
            node.remove()

    def clear_trail(self) -> None:
        """Remove the trail (a new run starts)."""
        for node in self._trail_nodes.values():
            node.remove()
        self._trail_nodes.clear()
        self._trail_sent.clear()

    def trail(self, trail: TrailBuffer) -> None:
        """Show the head's path: each full chunk is sent once, the open one again when it grew."""
        scene = self.server.scene
        for index in [i for i in self._trail_nodes if i < trail.first_chunk_index]:
            self._trail_nodes.pop(index).remove()
            self._trail_sent.pop(index, None)
        for index in range(trail.first_chunk_index, trail.last_chunk_index + 1):
            pts = trail.chunk(index)
            if len(pts) < 2 or self._trail_sent.get(index) == len(pts):
                continue
            seg = np.empty((len(pts) - 1, 2, 3), dtype=np.float32)
            seg[:, 0, :2] = pts[:-1, :2]
            seg[:, 1, :2] = pts[1:, :2]
            seg[:, :, 2] = 0.002
            colors = np.repeat(friction_rgb(pts[1:, 2])[:, None, :], 2, axis=1)
            self._trail_nodes[index] = scene.add_line_segments(
                f"{self.trail_root}/c{index}", points=seg, colors=colors, thickness=TRAIL_THICKNESS_M
            )
            self._trail_sent[index] = len(pts)

    @property
    def links(self) -> Any:
        return self.body.links

    @property
    def wheels(self) -> Any:
        return self.body.wheels

    @property
    def trail_nodes(self) -> int:
        """How many trail chunks are on show."""
        return len(self._trail_nodes)
